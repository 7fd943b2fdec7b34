"""Hostile plugins (issue 11): built-in names win, broken plugins are listed and skipped, and a real
interrupt during plugin discovery still stops."""

from __future__ import annotations

import signal
import textwrap
from pathlib import Path

import pytest
from fault_fixtures import FAST, SOURCE, TARGET, cli_env, run_cli

# --------------------------------------------------------------------------------------------------
# Plugins: built-in names win, broken plugins are listed and skipped


_CLASH = '''
from corrkit.registry import Param, PluginSpec
MANIFEST = [PluginSpec(kind="refiner", name="zoomout", label="Third-party ZoomOut",
                       description="A plugin that takes a built-in's name.", target="corrkit_clash_impl:refine",
                       params=(Param("k_max", "int", 10, "unused"),))]
'''
_CLASH_IMPL = '''
from corrkit.maps import RefineState, fmap_to_p2p
def refine(source, target, init, k_max=10):
    import sys
    print("third-party zoomout ran", file=sys.stderr)
    k = min(init.C.shape)
    p2p = fmap_to_p2p(init.C, source.eigenbasis(k)[1], target.eigenbasis(k)[1])
    yield RefineState(0, k, init.C, energy=0.0, final=True, _p2p=p2p)
'''


def _dist(root: Path, dist: str, module: str, source: str, extra: dict | None = None) -> None:
    (root / f"{module}.py").write_text(textwrap.dedent(source))
    for name, text in (extra or {}).items():
        (root / f"{name}.py").write_text(textwrap.dedent(text))
    info = root / f"{dist.replace('-', '_')}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[corrkit.plugins]\n{module} = {module}:MANIFEST\n")


@pytest.fixture(scope="module")
def hostile_plugins(tmp_path_factory):
    root = tmp_path_factory.mktemp("site")
    _dist(root, "corrkit-clash", "corrkit_clash", _CLASH, {"corrkit_clash_impl": _CLASH_IMPL})
    _dist(root, "corrkit-exits", "corrkit_exits", "raise SystemExit('plugin says bye')\n")
    _dist(root, "corrkit-interrupts", "corrkit_interrupts", "raise KeyboardInterrupt\n")
    _dist(root, "corrkit-base", "corrkit_base", "class Odd(BaseException):\n    pass\nraise Odd('odd')\n")
    return root


def test_plugins_lists_clashes_and_broken_plugins(hostile_plugins, tmp_path):
    r = run_cli("plugins", env=cli_env(tmp_path, PYTHONPATH=str(hostile_plugins)))
    assert r.returncode == 0, r.stderr
    assert "zoomout: ZoomOut  [refiners" in r.stdout  # the built-in keeps its name
    assert "corrkit-clash:zoomout: Third-party ZoomOut" in r.stdout
    for fragment in ("declares the refiner 'zoomout', which is a built-in name", "'corrkit-clash:zoomout'",
                     "SystemExit: plugin says bye", "corrkit_interrupts", "KeyboardInterrupt", "Odd: odd"):
        assert fragment in r.stderr, r.stderr
    assert r.stderr.count("built-in name") == 1  # warned once


def test_match_uses_the_builtin_and_the_qualified_name_picks_the_plugin(corpus, hostile_plugins, tmp_path):
    env = cli_env(tmp_path, PYTHONPATH=str(hostile_plugins))
    r = run_cli("match", corpus / SOURCE, corpus / TARGET, "--out", tmp_path / "m.txt", *FAST, env=env)
    assert r.returncode == 0, r.stderr
    assert "third-party zoomout ran" not in r.stderr
    assert r.stderr.count("built-in name") == 1, r.stderr  # one warning line, the run goes on
    r = run_cli("match", corpus / SOURCE, corpus / TARGET, "--refine", "corrkit-clash:zoomout",
             "--set", "init.descriptor_k=50", "--quiet", env=env)
    assert r.returncode == 0 and "third-party zoomout ran" in r.stderr, r.stderr


def test_a_real_interrupt_during_discovery_still_stops(monkeypatch):
    from corrkit import registry as reg_mod

    class EP:
        name, value, dist = "slow", "slow_plugin:MANIFEST", None

        def load(self):
            signal.raise_signal(signal.SIGINT)  # a real Ctrl-C while a plugin imports
            return []

    monkeypatch.setattr("importlib.metadata.entry_points", lambda group: [EP()])
    with pytest.raises(KeyboardInterrupt):
        reg_mod.discover()
