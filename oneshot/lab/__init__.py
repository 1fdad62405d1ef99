"""The experiment machinery: runs, studies, tables, benchmarks and the command line.

What turns the book's algorithms into its committed results.  Nothing here
defines an algorithm; it names methods, schedules units of work, records where
every number came from and writes the tables.

===============  ==========================================================="""
