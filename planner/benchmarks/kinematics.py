"""Benchmark: palm poses through the CasADi kinematics vs pinocchio's own FK.

Run ``python -m planner.benchmarks.kinematics`` (``--repeat``/``--number`` to change
the sampling). For each built-in setup it prints medians of:

- the one-time costs: ``load_robot`` without visuals in a fresh (cold) subprocess, the
  imports of that subprocess, and ``build_frame_kinematics`` for the two palm frames;
- one numeric evaluation of both palm poses [us], by
  - the baseline: ``pin.framesForwardKinematics`` + reading the two ``data.oMf[fid]``
    as 4x4 arrays (same process; ``q`` given, so no conversion is timed),
  - pinocchio's cheaper path ``forwardKinematics`` + two ``updateFramePlacement``
    (for reference),
  - the CasADi Function: ``f(theta)`` (returns DM), ``f(theta)`` converted to numpy,
    ``f.call([theta])``, and :class:`planner.kinematics.FramePoseEvaluator`
    (``Function.buffer()``), whose ratio to the baseline is the one the target
    (<= 3x) applies to;
- one step of the face IK (:func:`planner.seeds.face_ik_step`, the call each Levenberg-Marquardt
  iteration makes) [us], with the geometric Jacobian the planner uses and, as the baseline, with
  ``ca.jacobian`` of the palm centres and normals (``differentiated=True``, the planner's before),
  interleaved, with each one's SX instruction count; and the planner's step compiled to machine code
  (:mod:`planner.compiled`, where the machine has a C compiler) against the same step in CasADi's virtual machine;
- whole face IK runs (:func:`planner.seeds.face_ik`'s loop, :meth:`planner.seeds.FaceIKStep.run`) [us]: the loop in C
  compiled with the step against the same loop in Python around the same step (the baseline), towards near faces
  (it converges or relaxes) and far ones (it stalls and stops), with their iterations.
"""

from __future__ import annotations

import argparse
import functools
import statistics
import subprocess
import sys
import timeit
from pathlib import Path

import numpy as np

from planner.box import Face
from planner.kinematics import FramePoseEvaluator, build_frame_kinematics, configuration_from_angles
from planner.seeds import _parameters as step_parameters
from planner.seeds import face_ik_step

SETUPS = ("baxter", "dual_ur5", "dual_panda")

_COLD_LOAD = """
import time
t0 = time.perf_counter()
import planner.robot_model as rm
t1 = time.perf_counter()
rm.load_robot({name!r}, visuals=False)
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def _cold_load(name: str, runs: int) -> tuple[float, float]:
    """Median (import time, load_robot time) [s] over ``runs`` fresh interpreters."""
    imports, loads = [], []
    for _ in range(runs):
        out = subprocess.run([sys.executable, "-c", _COLD_LOAD.format(name=name)], check=True,
                             capture_output=True, text=True).stdout.split()
        imports.append(float(out[-2]))
        loads.append(float(out[-1]))
    return statistics.median(imports), statistics.median(loads)


def _median_us(fns: dict, number: int, repeat: int) -> dict[str, float]:
    """Median time per call [us] of each function, sampled in interleaved rounds.

    Interleaving puts every method under the same background load (the machine is
    shared), so the ratios are fairer than timing one method after the other.
    """
    samples: dict[str, list[float]] = {key: [] for key in fns}
    for _ in range(repeat):
        for key, fn in fns.items():
            samples[key].append(timeit.timeit(fn, number=number) / number * 1e6)
    return {key: statistics.median(values) for key, values in samples.items()}


def _bench_setup(name: str, *, number: int, repeat: int, cold_runs: int, seed: int) -> dict[str, float]:
    import pinocchio as pin

    from planner.robot_model import load_robot

    robot = load_robot(name, visuals=False)
    model = robot.model
    fids = [robot.palms[arm].frame_id for arm in robot.arms]
    f0, f1 = fids

    build_s = statistics.median(
        timeit.repeat(lambda: build_frame_kinematics(model, fids), number=1, repeat=5))
    f = build_frame_kinematics(model, fids)
    evaluate = FramePoseEvaluator(f)

    rng = np.random.default_rng(seed)
    lower, upper = robot.sampling_limits
    theta = rng.uniform(lower, upper)
    q = configuration_from_angles(model, theta)
    data = model.createData()

    def pinocchio_frames():
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[f0].homogeneous, data.oMf[f1].homogeneous

    def pinocchio_two_frames():
        pin.forwardKinematics(model, data, q)
        return pin.updateFramePlacement(model, data, f0).homogeneous, \
            pin.updateFramePlacement(model, data, f1).homogeneous

    def casadi_call():
        return f(theta)

    def casadi_call_numpy():
        T0, T1 = f(theta)
        return np.asarray(T0), np.asarray(T1)

    def casadi_function_call():
        return f.call([theta])

    def casadi_buffer():
        return evaluate(theta)

    # The benchmark measures the right thing: both paths give the same poses.
    for T_cas, T_pin in zip(casadi_buffer(), pinocchio_frames(), strict=True):
        err = float(np.abs(T_cas - T_pin).max())
        if err > 1e-12:
            raise RuntimeError(f"{name}: CasADi and pinocchio palm poses differ by {err:.3g}")

    # One face IK step towards faces at the palms of another random posture (the planner's typical call),
    # with the planner's step (compiled where a C compiler is found), the same step in CasADi's virtual machine,
    # and the differentiated baseline (in the virtual machine); they must give the same step (the compiled one
    # bit for bit).
    compiled_step = robot.face_ik_step
    geometric = face_ik_step(robot, compile=False)
    differentiated = face_ik_step(robot, differentiated=True, compile=False)
    poses = robot.palm_poses(rng.uniform(lower, upper))
    faces = tuple(Face(arm, poses[arm], (0.1, 0.1), 0.3) for arm in robot.arms)
    x = np.concatenate([theta, step_parameters(faces, 0.02, 1e-3, 1.0)])
    step_gap = float(np.abs(geometric(x)[0] - differentiated(x)[0]).max())
    if step_gap > 1e-8:
        raise RuntimeError(f"{name}: the face IK steps differ by {step_gap:.3g}")
    if compiled_step(x)[0].tobytes() != geometric(x)[0].tobytes():
        raise RuntimeError(f"{name}: the compiled face IK step differs from the virtual machine's")

    result = {
        "nv": model.nv,
        "instructions": f.n_instructions(),
        "build_ms": build_s * 1e3,
        "step_instructions": geometric.function.n_instructions(),
        "step_ad_instructions": differentiated.function.n_instructions(),
        "step_compiled": compiled_step.function.class_name() != "SXFunction",
    }
    result.update(_median_us({
        "pin_frames_us": pinocchio_frames,
        "pin_two_frames_us": pinocchio_two_frames,
        "ca_call_us": casadi_call,
        "ca_call_numpy_us": casadi_call_numpy,
        "ca_function_call_us": casadi_function_call,
        "ca_buffer_us": casadi_buffer,
        "step_us": lambda: geometric(x),
        "step_compiled_us": lambda: compiled_step(x),
        "step_ad_us": lambda: differentiated(x),
    }, number, repeat))
    # Whole face IK runs with the planner's step: the loop in C (FaceIKStep.run, where the step is compiled) against
    # the same loop in Python around the same step (run_python, the baseline), from the rest posture towards those
    # faces and towards faces out of reach (the planner's screens that fail: they stall and relax); bit for bit alike.
    far = []
    for f in faces:  # each face 3 m further along x, y and z
        T = f.T_world_face.copy()
        T[:3, 3] += 3.0
        far.append(Face(f.name, T, f.half_extents, f.width))
    runs = {}
    for label, target in (("near", faces), ("far", tuple(far))):
        args = (np.clip(robot.rest, robot.lower, robot.upper), step_parameters(target, 0.02, 1e-3, 1.0), 30, 1e-10,
                1e-3, True)
        native, python = compiled_step.run(*args), compiled_step.run_python(*args)
        if native[0].tobytes() != python[0].tobytes() or native[1:] != python[1:]:
            raise RuntimeError(f"{name}: the face IK's loop in C differs from its loop in Python ({label})")
        result[f"ik_{label}_iterations"] = native[3]
        runs[f"ik_{label}_us"] = functools.partial(compiled_step.run, *args)
        runs[f"ik_{label}_python_us"] = functools.partial(compiled_step.run_python, *args)
    result["ik_loop_in_c"] = compiled_step.loop is not None
    result.update(_median_us(runs, max(1, number // 20), repeat))
    result["import_s"], result["load_s"] = _cold_load(name, cold_runs)
    return result


def _label(name: str) -> str:
    return Path(name).stem if name.endswith(".toml") else name


def _table(title: str, header: str, lines: list[str]) -> None:
    print(title)
    print(header)
    print("-" * len(header))
    print("\n".join(lines))
    print()


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table; returns 0."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--number", type=int, default=2000, help="calls per timing sample")
    parser.add_argument("--repeat", type=int, default=9, help="timing samples (median reported)")
    parser.add_argument("--cold-runs", type=int, default=3, help="fresh subprocesses for the cold load")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("setups", nargs="*", default=list(SETUPS))
    args = parser.parse_args(argv)

    rows = {name: _bench_setup(name, number=args.number, repeat=args.repeat, cold_runs=args.cold_runs,
                               seed=args.seed) for name in args.setups}

    _table(f"Palm poses (both palms, one evaluation), medians of {args.repeat} x {args.number} calls [us]; "
           "ratio = buffer / pinocchio framesForwardKinematics (baseline); "
           "vs FK+2 = buffer / (forwardKinematics + 2 updateFramePlacement)",
           f"{'setup':<11} {'nv':>3} {'SX ops':>6} {'pin fFK':>8} {'pin FK+2':>8} {'f(x)':>8} "
           f"{'f(x)->np':>8} {'f.call':>8} {'buffer':>8} {'ratio':>6} {'vs FK+2':>7}",
           [f"{_label(name):<11} {r['nv']:>3} {r['instructions']:>6} {r['pin_frames_us']:>8.2f} "
            f"{r['pin_two_frames_us']:>8.2f} {r['ca_call_us']:>8.2f} {r['ca_call_numpy_us']:>8.2f} "
            f"{r['ca_function_call_us']:>8.2f} {r['ca_buffer_us']:>8.2f} "
            f"{r['ca_buffer_us'] / r['pin_frames_us']:>6.2f} {r['ca_buffer_us'] / r['pin_two_frames_us']:>7.2f}"
            for name, r in rows.items()])
    _table(f"One face IK step (through its buffer), medians of {args.repeat} x {args.number} calls [us]: the "
           "geometric Jacobian (the planner's) against ca.jacobian of the palm vectors (baseline), both in CasADi's "
           "virtual machine; then robot.face_ik_step, the planner's, compiled (planner.compiled; 'no': no compiler, "
           "the virtual machine), against the virtual machine's",
           f"{'setup':<11} {'SX ops':>6} {'step':>8} {'SX ops AD':>9} {'step AD':>8} {'ratio':>6} "
           f"{'compiled':>8} {'step':>8} {'ratio':>6}",
           [f"{_label(name):<11} {r['step_instructions']:>6} {r['step_us']:>8.2f} {r['step_ad_instructions']:>9} "
            f"{r['step_ad_us']:>8.2f} {r['step_us'] / r['step_ad_us']:>6.2f} "
            f"{'yes' if r['step_compiled'] else 'no':>8} {r['step_compiled_us']:>8.2f} "
            f"{r['step_compiled_us'] / r['step_us']:>6.2f}" for name, r in rows.items()])
    _table(f"Whole face IK runs from the rest posture, medians of {args.repeat} x {max(1, args.number // 20)} runs "
           "[us]: "
           "the Levenberg-Marquardt loop in C (robot.face_ik_step.run; 'no': no compiler, the loop in Python) against "
           "the same loop in Python around the same step (baseline), towards faces at a random posture's palms "
           "(near) and 3 m away (far: it stalls, relaxes and stops, as a failing screen does)",
           f"{'setup':<11} {'in C':>5} {'near it':>7} {'C':>8} {'Python':>8} {'ratio':>6} {'far it':>6} {'C':>8} "
           f"{'Python':>8} {'ratio':>6}",
           [f"{_label(name):<11} {'yes' if r['ik_loop_in_c'] else 'no':>5} {r['ik_near_iterations']:>7} "
            f"{r['ik_near_us']:>8.1f} {r['ik_near_python_us']:>8.1f} {r['ik_near_us'] / r['ik_near_python_us']:>6.2f} "
            f"{r['ik_far_iterations']:>6} {r['ik_far_us']:>8.1f} {r['ik_far_python_us']:>8.1f} "
            f"{r['ik_far_us'] / r['ik_far_python_us']:>6.2f}" for name, r in rows.items()])
    _table(f"One-time costs, medians: load_robot cold ({args.cold_runs} fresh subprocesses, no visuals), "
           "their imports, build_frame_kinematics (5 builds)",
           f"{'setup':<11} {'imports [s]':>11} {'load [s]':>9} {'build [ms]':>10}",
           [f"{_label(name):<11} {r['import_s']:>11.3f} {r['load_s']:>9.3f} {r['build_ms']:>10.2f}"
            for name, r in rows.items()])
    return 0


if __name__ == "__main__":
    from . import run_main

    raise SystemExit(run_main(main))
