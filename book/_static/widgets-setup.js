/* Prepares a page for the local @jupyter-widgets/html-manager (embed-amd.js).
 *
 * _config.yml loads this between require.js and embed-amd.js, on the pages
 * that carry widget state (myst-nb's nb_ipywidgets_js).
 *
 * 1. Where the html-manager lives. embed-amd.js defines its modules by name,
 *    and require.js would place a module named
 *    "@jupyter-widgets/html-manager/dist/libembed-amd" under the page's own
 *    folder. The bundle fetches its icon fonts from next to that module, so
 *    the name is mapped to the folder the file is really served from.
 *
 * 2. Widget labels and MathJax 3. @jupyter-widgets/base typesets a widget's
 *    description through MathJax 2's MathJax.Hub.Queue whenever a global
 *    MathJax exists, and the embedding manager offers no other typesetter
 *    (ipywidgets issue 3849). The book loads MathJax 3, which has no Hub, so
 *    every labelled widget raised a TypeError. MathJax 3 is given the one
 *    entry point that is called, implemented with its own typesetPromise.
 */
(function () {
  "use strict";
  var script = document.currentScript.src.split("?")[0];
  var staticRoot = script.slice(0, script.lastIndexOf("/") + 1);
  window.requirejs.config({
    paths: { "@jupyter-widgets/html-manager/dist": staticRoot + "thirdparty/html-manager" },
  });

  // Widgets are rendered on the window's load event, after the deferred
  // MathJax script has replaced its configuration object by MathJax itself;
  // this listener is registered before embed-amd.js registers its own.
  window.addEventListener("load", function () {
    var mathjax = window.MathJax;
    if (!mathjax || mathjax.Hub) {
      return;
    }
    // Without typesetPromise MathJax itself failed to load (the page then
    // shows raw TeX anyway); a label is then left as plain text.
    var ready = typeof mathjax.typesetPromise === "function";
    mathjax.Hub = {
      Queue: function (command) {
        if (!ready) {
          return Promise.resolve();
        }
        var element = command[2];
        return mathjax.startup.promise.then(function () {
          return mathjax.typesetPromise([element]);
        });
      },
    };
  });
})();
