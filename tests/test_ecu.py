"""Exported laws on an ECU-class core: cross-compiled for a Cortex-M4F and run on QEMU's mps2-an386.

Needs arm-none-eabi-gcc, newlib and qemu-system-arm (``make ecu`` installs them); skipped, with
the reason, where they are missing. The whole check over every designed law is
``benchmarks/ecu.py``; here two small laws, short sequences.
"""

from __future__ import annotations

import numpy as np
import pytest
from quick_laws import quick_laws

from ceps_ctrl import ecu, export_c, export_host
from plant.ceps import load_params
from studies import sequences

REASON = ecu.missing_tools()
pytestmark = pytest.mark.skipif(REASON is not None, reason=f"ECU check skipped: {REASON}")
N_STEPS = 300


@pytest.fixture(scope="module")
def setup():
    plant = load_params()
    laws = quick_laws(plant)
    return laws, sequences.record(plant, laws["map"], names=("lissajous",))["lissajous"]


@pytest.mark.parametrize("name", ["map", "static"])
def test_law_on_the_emulated_cortex_m4f(setup, tmp_path, name):
    """On the emulated core the law's outputs are those of the host's single-precision build of the
    same files (bit for bit: both IEEE single, no contraction under -std=c99; or within float
    rounding where the two libms differ), every step counts 0 < n <= 5,000 instructions, flash
    and RAM are within 16 KB, and the stack measured on the core is at least the static depth
    of the law's own frames."""
    laws, seq = setup
    law = laws[name]
    c = export_c.export_law(law.model, law.params, law.xc0(), name, "single")
    build = ecu.compile_law(c, tmp_path / "arm")
    U = np.float32(sequences.inputs(seq, law.model.input_names)[:N_STEPS]).astype(float)
    run = ecu.run(c, build, U, timeout=120)
    host = export_host.replay(export_host.build(c, tmp_path / "host"), c, U)
    scale = np.maximum(np.max(np.abs(host), axis=0), 1.0)
    assert np.all(run.status == 0)
    assert np.max(np.abs(run.y - host) / scale) <= 1e-6
    # SysTick at the boards's 25 MHz under -icount shift=5 (32 ns per instruction): 0.8 ticks each
    assert abs(run.ticks_per_instruction - 25e6 * 2**ecu.ICOUNT_SHIFT * 1e-9) <= 1e-3
    assert np.all(run.instructions > 50) and np.max(run.instructions) <= 5000
    fp = ecu.footprint(c, build)
    assert 0 < fp["flash"] <= 16 * 1024 and 0 < fp["ram"] <= 16 * 1024
    static, outside = ecu.stack_depth(c, build)
    assert 0 < static <= run.stack
    assert "fmaxf" in outside  # the saturation's libm call lies outside the law's objects


def test_double_precision_is_refused_for_the_fpu(setup, tmp_path):
    laws, _ = setup
    law = laws["map"]
    c = export_c.export_law(law.model, law.params, law.xc0(), "map", "double")
    with pytest.raises(Exception, match="single"):
        ecu.compile_law(c, tmp_path)
