"""The loop's background imports (comshift.sim.background)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from comshift.sim.background import BackgroundImports


def _py(code: str) -> str:
    res = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                         text=True, check=True, timeout=120)
    return res.stdout.strip()


def test_the_loop_modules_start_without_pandas() -> None:
    # what runs before the loop must not pay for pandas: run() imports it beside the loop
    out = _py("""
        import sys
        import comshift.sim.run, comshift.sim.mujoco_loop
        print('pandas' in sys.modules)
    """)
    assert out == "False"


def test_modules_are_imported_in_a_thread_and_the_interval_restored() -> None:
    out = _py("""
        import sys, threading
        from comshift.sim.background import BackgroundImports
        before = sys.getswitchinterval()
        with BackgroundImports(["json.tool", "colorsys"]) as bg:
            during = sys.getswitchinterval()
        bg.wait()
        print('json.tool' in sys.modules, 'colorsys' in sys.modules,
              during < before, sys.getswitchinterval() == before)
    """)
    assert out == "True True True True"


def test_a_failing_import_is_left_to_the_real_import() -> None:
    with BackgroundImports(["comshift_no_such_module_xyz", "colorsys"]) as bg:
        pass
    bg.wait()
    with pytest.raises(ModuleNotFoundError, match="comshift_no_such_module_xyz"):
        __import__("comshift_no_such_module_xyz")


def test_nothing_starts_when_everything_is_imported() -> None:
    interval = sys.getswitchinterval()
    with BackgroundImports(["sys", "os"]) as bg:
        assert bg.names == ()
        assert sys.getswitchinterval() == interval
