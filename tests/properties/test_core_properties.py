"""Random swarms and walls: the core's outputs are finite and deterministic."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from dgf_mav.core import Controller, Scene


@st.composite
def scenes(draw):
    walls = []
    targets = {}
    count = draw(st.integers(1, 2))
    for w in range(count):
        angle = draw(st.floats(-1.2, 1.2))
        north = 30.0 + 40.0 * w
        tangent = np.array([np.sin(angle), np.cos(angle)])
        center = np.array([north, 0.0])
        start, end = center - 60 * tangent, center + 60 * tangent
        holes = []
        offsets = sorted(draw(st.lists(st.floats(-45, 45), min_size=1, max_size=3, unique=True)))
        kept = []
        for off in offsets:
            if not kept or off - kept[-1] > 8:
                kept.append(off)
        normal = np.array([-tangent[1], tangent[0]])
        if normal[0] < 0:
            normal = -normal
        for k, off in enumerate(kept):
            name = f"w{w}h{k}"
            c = center + off * tangent
            holes.append((name, tuple(c), draw(st.floats(2.5, 6.0))))
            targets[name] = tuple(c + 15 * normal)
        walls.append((tuple(start), tuple(end), holes))
    return Scene.build(walls, targets)


@settings(max_examples=60, deadline=None)
@given(
    scene=scenes(),
    n=st.integers(1, 40),
    seed=st.integers(0, 2**31),
    algo=st.sampled_from(["dgf", "flocking"]),
    spread=st.floats(0.0, 60.0),
)
def test_outputs_finite_and_deterministic(scene, n, seed, algo, spread):
    rng = np.random.default_rng(seed)
    q0 = rng.normal(scale=max(spread, 1e-3), size=(n, 2)) + np.array([0.0, 0.0])
    if n > 1 and spread == 0.0:
        q0[1] = q0[0]  # coincident UAVs must not produce NaN (σ-norm is smooth at 0)
    p0 = rng.normal(scale=2.0, size=(n, 2))
    active = rng.random(n) > 0.1

    def run():
        ctrl = Controller(scene, n, algo=algo)
        q, p = q0.copy(), p0.copy()
        outs = []
        for k in range(40):
            out = ctrl.step(q, p, k * 0.05, active)
            assert np.isfinite(out.u).all()
            assert np.isfinite(out.u_alpha).all() and np.isfinite(out.u_beta).all()
            assert (out.u[~active] == 0).all()
            assert set(np.unique(out.state)) <= {0, 1, 2, 3, 4}
            q = q + p * 0.05 + 0.5 * out.u * 0.0025
            p = p + out.u * 0.05
            outs.append(out.u)
        return np.array(outs)

    np.testing.assert_array_equal(run(), run())
