"""Every number says where it was made, down to the CPU's vector extensions.

The run record names the CPU fully enough to tell two floating-point paths apart; every
committed expert summary, search record and shipped demonstration carries the commit, the
CPU, the cores, the threads and the evaluation seeds, or says that one was not recorded
(with the commit that added the file); a demonstration recorded now carries the run record;
and the migration that added those fields left the demonstrations' digests, which the
committed units' keys hold, alone.
"""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from oneshot.demos import Demonstration
from oneshot.evaluate import TEST_SEED, VALIDATION_SEED, evaluation_starts
from oneshot.lab import provenance, shipped
from oneshot.lab.provenance import NOT_RECORDED, VECTOR_EXTENSIONS

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "book" / "results"
ENVS = ["CartPole-v1", "Pendulum-v1", "Hopper-v5"]
SEARCHES = ["Pendulum-v1", "Hopper-v5"]
CPU = {"cpu", "cpu_vendor", "cpu_family", "cpu_model", "cpu_stepping", "vector_extensions",
       "torch_cpu_capability"}
COMMIT = re.compile(r"[0-9a-f]{40}")
AMD_CPUINFO = """processor\t: 0
vendor_id\t: AuthenticAMD
cpu family\t: 25
model\t\t: 17
model name\t: AMD EPYC
stepping\t: 1
flags\t\t: fpu sse sse2 ssse3 fma sse4_1 sse4_2 avx avx2 avx512f avx512_vnni sha_ni

processor\t: 1
vendor_id\t: SomeoneElse
"""
ARM_CPUINFO = """processor\t: 0
BogoMIPS\t: 243.75
Features\t: fp asimd evtstrm aes sha1 asimdhp asimddp sve sve2
CPU implementer\t: 0x41
CPU architecture: 8
CPU variant\t: 0x1
CPU part\t: 0xd40
CPU revision\t: 1
"""


def test_machine_names_the_cpu_its_vector_extensions_and_torchs_kernels():
    made = provenance.machine()
    assert set(made) >= CPU | {"cores", "torch_threads", "python", "torch", "date"}
    assert made["torch_cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert made["torch_threads"] == torch.get_num_threads() and made["cores"] >= 1
    if not Path("/proc/cpuinfo").exists():
        pytest.skip("no /proc/cpuinfo to compare with")
    cpuinfo = Path("/proc/cpuinfo").read_text()
    flags = set(re.search(r"^(?:flags|Features)\s*:(.*)$", cpuinfo, re.M).group(1).split())
    assert made["vector_extensions"] == [name for name in VECTOR_EXTENSIONS if name in flags]
    assert made["vector_extensions"], "this machine's CPU names none of the known extensions"
    for field, key in (("cpu_vendor", "vendor_id"), ("cpu_family", "cpu family"),
                       ("cpu_model", "model"), ("cpu_stepping", "stepping")):
        if found := re.search(rf"^{key}\s*:(.*)$", cpuinfo, re.M):
            assert made[field] == found.group(1).strip()


@pytest.mark.parametrize(("text", "expected"), [
    (AMD_CPUINFO, {"cpu": "AMD EPYC", "cpu_vendor": "AuthenticAMD", "cpu_family": "25",
                   "cpu_model": "17", "cpu_stepping": "1",
                   "vector_extensions": ["sse2", "ssse3", "sse4_1", "sse4_2", "avx", "avx2",
                                         "fma", "avx512f", "avx512_vnni"]}),
    (ARM_CPUINFO, {"cpu_vendor": "0x41", "cpu_family": "8", "cpu_model": "0xd40",
                   "cpu_stepping": "1",
                   "vector_extensions": ["asimd", "asimdhp", "asimddp", "sve", "sve2"]}),
    (None, {"cpu_vendor": "unknown", "cpu_family": "unknown", "cpu_model": "unknown",
            "cpu_stepping": "unknown", "vector_extensions": []}),
], ids=["x86", "arm", "no-cpuinfo"])
def test_machine_reads_the_first_processor_of_an_x86_or_arm_cpuinfo(monkeypatch, tmp_path,
                                                                       text, expected):
    cpuinfo = tmp_path / "cpuinfo"
    if text is not None:
        cpuinfo.write_text(text)
    monkeypatch.setattr(provenance, "CPUINFO", cpuinfo)
    made = provenance.machine()
    assert {field: made[field] for field in expected} == expected


def test_cores_are_one_where_the_system_cannot_count_them(monkeypatch):
    monkeypatch.delattr(provenance.os, "sched_getaffinity", raising=False)
    monkeypatch.setattr(provenance.os, "cpu_count", lambda: None)
    assert provenance.cores() == 1


def check_run_record(made: dict, where: str) -> None:
    """The fields every committed record carries, each known or explicitly not recorded."""
    commit = made.get("git_commit")
    assert commit == NOT_RECORDED or COMMIT.fullmatch(str(commit)), f"{where}: commit {commit!r}"
    if commit == NOT_RECORDED:
        assert COMMIT.fullmatch(str(made.get("committed_in"))), f"{where}: no committed_in"
    assert isinstance(made.get("cpu"), str) and made["cpu"], f"{where}: no cpu"
    extensions = made.get("vector_extensions")
    assert extensions == NOT_RECORDED or (
        isinstance(extensions, list) and set(extensions) <= set(VECTOR_EXTENSIONS)
    ), f"{where}: vector extensions {extensions!r}"
    for field in ("cores", "torch_threads"):
        value = made.get(field)
        assert value == NOT_RECORDED or (type(value) is int and value >= 1), f"{where}: {field}"


@pytest.mark.parametrize("env_id", ENVS)
def test_every_shipped_expert_summary_says_where_it_was_made_and_scored(env_id):
    summary = json.loads((shipped.expert_dir(env_id) / "summary.json").read_text())
    check_run_record(summary["provenance"], f"{env_id} summary")
    assert summary["evaluation_seeds"] == {"first": TEST_SEED, "count": 100}
    if recovered := summary.get("evaluation_seeds_recovered"):  # re-scored on those seeds
        rescore = recovered["rescore"]
        assert rescore["evaluation_seeds"] == summary["evaluation_seeds"]
        assert rescore["eval_mean"] == summary["eval_mean"]
        check_run_record(rescore["provenance"], f"{env_id} re-score")
        assert isinstance(rescore["provenance"]["vector_extensions"], list)


@pytest.mark.parametrize("env_id", SEARCHES)
def test_every_expert_search_record_says_where_it_was_made_and_scored(env_id):
    search = json.loads((RESULTS / "experts" / f"{env_id}-search.json").read_text())
    check_run_record(search["provenance"], f"{env_id} search")
    assert search["evaluation_seeds"] == {"first": VALIDATION_SEED, "count": 100}


@pytest.mark.parametrize("env_id", ENVS)
def test_every_shipped_demonstration_says_where_it_was_made(env_id):
    demo = Demonstration.load(shipped.demo_path(env_id), env_id)
    check_run_record(demo.provenance, f"{env_id} demonstration")
    assert demo.provenance["evaluation_seeds"] == provenance.evaluation_blocks()
    assert not any(demo.seed in starts for starts in evaluation_starts())


def committed_demo_digests() -> dict[str, set[str]]:
    """Every demonstration digest a committed unit's key holds, by environment."""
    found: dict[str, set[str]] = {}
    units = [*(RESULTS / "study").rglob("*.json"),
             *(RESULTS / "reproduction" / "units").glob("*.json"),
             *(RESULTS / "hopper" / "units").glob("*.json")]
    for path in units:
        settings = json.loads(path.read_text())["unit"]["settings"]
        digest = settings.get("demo") or settings.get("sources", {}).get("shipped_demo")
        if digest:
            found.setdefault(settings["env"], set()).add(digest)
    return found


def test_the_shipped_demonstrations_are_the_ones_the_committed_units_were_keyed_by():
    found = committed_demo_digests()
    assert set(found) == set(ENVS)
    for env_id in ENVS:
        demo = Demonstration.load(shipped.demo_path(env_id), env_id)
        assert found[env_id] == {demo.digest()}, env_id


def test_a_demonstration_recorded_by_the_command_line_carries_the_run_record(tmp_path):
    out = tmp_path / "demo.npz"
    result = subprocess.run([sys.executable, "-m", "oneshot", "demo", "--env", "CartPole-v1",
                             "--seed", "5", "--out", str(out)], capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stderr
    made = Demonstration.load(out, "CartPole-v1").provenance
    check_run_record(made, "recorded demonstration")
    here = provenance.machine()
    assert COMMIT.fullmatch(made["git_commit"]) and "git_dirty" in made
    assert {field: made[field] for field in CPU | {"cores"}} == {
        field: here[field] for field in CPU | {"cores"}}
    assert made["torch_threads"] >= 1 and "packages" in made
    assert made["evaluation_seeds"] == provenance.evaluation_blocks()
    assert "demo --env CartPole-v1 --seed 5" in made["command"]
    assert made["expert"]["command"].startswith("python -m oneshot expert --env CartPole-v1")
