"""Chatter is found on the current as well as on the angle: a law that chatters only in the current.

The law: the standard map plus the raw, unfiltered difference of a quantised motor-angle reading
times a large gain (a derivative term a calibrator might add for damping). A 12-bit angle reading
with noise of half a step toggles between levels while the column rests, so the difference is a
train of spikes of one quantisation step per sample: the current target chatters, while the torsion
bar and the column's inertia filter the motion so that the wheel angle barely moves. The angle-based
limit-cycle check of the hold sees nothing; the band-limited current against the frictionless
reference's finds it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ceps_ctrl import params as param_sets
from ceps_ctrl.model import Signal
from controllers import standard_map
from controllers.base import LawSpec
from plant.ceps import load_params
from plant.friction import frictionless
from studies.compare import bench
from studies.compare.compare import STUDY
from studies.compare.scenario import with_noise

GAIN = 20.0  # N m s/rad at the column on the raw motor-angle difference


@dataclass(frozen=True)
class RawDerivativeParams:
    map: standard_map.StandardMapParams


def update(xc, m, p: RawDerivativeParams):
    t = standard_map.map_terms(xc, m, p.map)
    Ts = 1.0 / p.map.sample_rate
    w_raw = (m.theta_m_s - xc.theta_m_prev) / Ts / p.map.n_w  # column speed by a raw difference [rad/s]
    cmd, sent = standard_map.slewed(
        standard_map.command(t.T_boost + t.T_damp - GAIN * w_raw, p.map), xc, p.map
    )
    return {**t.nxt, **sent}, {**cmd, "T_raw": -GAIN * w_raw}


def raw_law(params: RawDerivativeParams):
    outputs = standard_map.OUTPUTS + (Signal("T_raw", "N*m", "raw derivative term"),)
    return standard_map.map_law_model(
        "raw_derivative",
        standard_map.STATES + standard_map.SLEW,
        outputs,
        RawDerivativeParams,
        update,
        params.map,
        params,
    )


SPEC = LawSpec("raw_derivative", "map plus a raw motor-angle derivative", RawDerivativeParams, raw_law,
               design=lambda *a: None, sensors=tuple(s.name for s in standard_map.INPUTS))  # fmt: skip


def test_a_law_chattering_only_in_the_current_is_found():
    sc = STUDY.scenario({})
    q = 2 * math.pi / 4096
    p = param_sets.replace(with_noise(load_params(), sc.sensors), **{"sensors.theta_m.noise_std": 0.5 * q})
    law = SPEC.law(RawDerivativeParams(standard_map.load_params()))
    args = (sc.ramp_hold, sc.hold_load, sc.limit_cycle, sc.integration, "hold", sc.chatter)
    r = bench.ramp_hold(p, law, *args)
    ref = bench.ramp_hold(frictionless(p, sc.frictionless_scale), standard_map.law(), *args)
    mp = bench.ramp_hold(p, standard_map.law(), *args)
    # the angle alone shows no oscillation: the old check passes the law
    assert not r.metrics["limit_cycle"]
    assert r.metrics["residual"] < sc.limit_cycle.lc_angle
    hit, where = bench.chatter_of(r, ref, sc.chatter, sc.limit_cycle.decay)
    assert hit and "i_m" in where, where
    assert r.metrics["band_i_m"] > 10 * mp.metrics["band_i_m"]
    # the map on the same sensors does not chatter
    assert not bench.chatter_of(mp, ref, sc.chatter, sc.limit_cycle.decay)[0]
