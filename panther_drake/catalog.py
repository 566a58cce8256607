"""What the ``panther`` command line offers, by name, with no imports.

The command line checks names against these tables before it imports anything heavy
(pydrake, numba), so ``panther --help`` and a rejected argument answer at once.  Each
registry that does the work (the scenarios of :mod:`panther_drake.sim.scenario`, the
studies of :mod:`panther_drake.studies`, the terrains of
:mod:`panther_drake.planning.terrains`, the benchmarks, the MIP back ends of
:mod:`panther_drake.planning.solvers`) has exactly these keys (``tests/test_cli.py``).
"""

from __future__ import annotations

#: The figure formats ``--plot FILE`` writes (by the file's suffix, or ``--plot-format``).
FIGURE_FORMATS: tuple[str, ...] = ("png", "svg", "pdf")

#: ``panther sim NAME``: name -> one-line description.
SCENARIOS: dict[str, str] = {
    "stand": "Panther drops from 5 cm in a crouch, stands up to its nominal height and "
             "holds it",
    "r1-stand": "R1 (one leg on a boom) drops in a crouch and stands to a 0.20 m hip height",
    "r2-stand": "R2 (two legs, torso pitch, on a boom) drops in a crouch and stands",
    "trot-walk": "Panther trots (walking trot, Table B.2) at 0.5 m/s in x on the full control "
                 "stack with the RF-MPC (Fig. 3.11)",
    "trot-walk-sideways": "Panther trots sideways at 0.3 m/s (walking trot, Table B.2) with "
                          "the RF-MPC",
    "trot-walk-turn": "Panther trots at 0.3 m/s in x while turning at 0.5 rad/s (walking "
                      "trot, Table B.2; speed and yaw rate chosen) with the RF-MPC",
    "trot-run": "Panther runs a trot with a full aerial phase (Table B.2, Exp. TrotRun) at "
                "0.5 m/s (Fig. 3.12)",
    "bound": "Panther bounds at 1 m/s (Table B.2, Exp. Bound; the bounding reference of "
             "Section 3.3.5) with touchdowns from the contact observer (Fig. 3.13)",
    "pose": "Panther stands and tracks commanded height, pitch and yaw steps (Table B.2, "
            "Exp. Pose) (Fig. 3.9)",
    "balance": "Panther stands on a platform pivoted on a sphere that tilts in roll and "
               "pitch (0.2 rad) and keeps its body level (Table B.2, Exp. Balance) "
               "(Fig. 3.10)",
    "squat-jump": "Panther squat-jumps from a crouch (Section 2.6: the point-mass TO's "
                  "feed-forward, the QP wrench controller, the landing from the contact "
                  "observer) (Figs. 2.10-2.12)",
    "backflip": "Panther tumbles backward off an 80 mm stage through the upright pose "
                "(the Euler singularity) and lands upside down: a collocation TO's "
                "reference tracked by the RF-MPC (Table B.2, Exp. Backflip) (Section 3.5.4, "
                "Figs. 3.14-3.16)",
    "twist-jump": "Panther jumps off a 45 deg slope with a backflip and a half twist: the "
                  "24-variable TO's reference tracked by the RF-MPC (Table B.1, Acro. "
                  "Mnvr.) on the full plant (Section 3.3.3, Fig. 3.5)",
}

#: ``panther robot check NAME`` and ``panther sim ... --robot NAME``: the shipped robot
#: descriptions (``models/robots/NAME.yaml``) -> one-line description.  All but Panther
#: need the ``example-robot-data`` package (``pip install 'panther-drake[robots]'``).
ROBOTS: dict[str, str] = {
    "panther": "Panther, the dissertation's 5.5 kg quadruped (Table 2.1)",
    "go1": "Unitree Go1 (example-robot-data)",
    "a1": "Unitree A1 (example-robot-data; its URDF has no transmissions)",
    "solo12": "ODRI Solo12 (example-robot-data; .stl collision meshes replaced by spheres, "
              "torque and speed limits from the motors)",
}

#: The scenarios that run the full control stack (``--plot`` and ``--teleop`` apply).
LOCOMOTION_SCENARIOS: tuple[str, ...] = (
    "trot-walk", "trot-walk-sideways", "trot-walk-turn", "trot-run", "bound", "pose",
    "balance")

#: The maneuver scenarios (``--plot`` applies; their figures are Figs. 2.11-2.12, 3.5 and
#: 3.16).
MANEUVER_SCENARIOS: tuple[str, ...] = ("squat-jump", "backflip", "twist-jump")

#: ``panther sim backflip --stage-height M``: the stages it accepts (m), chosen up to 0.2,
#: where the front legs still reach the stage with the hind feet on the ground (the body is
#: 0.301 m long, Table 2.1).
STAGE_HEIGHT_RANGE: tuple[float, float] = (0.0, 0.2)
#: ``panther sim twist-jump --slope-deg D``: the slopes it accepts (deg), chosen 30-60,
#: around the thesis' 45 deg and its 53.6 deg perturbation.
SLOPE_RANGE_DEG: tuple[float, float] = (30.0, 60.0)

#: ``panther study NAME``: name -> one-line description.
STUDIES: dict[str, str] = {
    "singularity": "pose control near the Euler-angle singularity (Fig. 3.1)",
    "trot": "walking trot to 0.5 m/s (Fig. 3.3)",
    "bound": "bounding to 2.5 m/s, periodic orbit (Fig. 3.4)",
    "linearization": "scheme 1 vs 2 under a 27 N push (Fig. 3.6)",
    "twist-jump": "backflip with a twist off a 45 deg slope (Fig. 3.5); solves a SNOPT TO "
                  "first (about a minute; cached on disk)",
    "robustness": "full-stack trot-walk, 20 seeded trials with a random lateral push of up "
                  "to 27 N and a +-10 % mass error (minutes)",
    "monte-carlo": "full-stack Monte-Carlo robustness of a locomotion scenario on Dask: "
                   "--runs seeded trials with drawn plant, sensor, ground, push, terrain "
                   "and latency perturbations, success inside the health envelope "
                   "(minutes; resumable with --out)",
    "backflip-trials": "controlled tumble on the full stack: --runs seeded trials (default "
                       "10) as mean and std tube, the 130 mm stage and the EA-MPC (Fig. "
                       "3.16; minutes)",
}

#: The largest ``panther study backflip-trials --runs`` (each run simulates 2 s of the
#: full stack).
MAX_STUDY_RUNS = 50
#: The largest ``panther study monte-carlo --runs`` and ``robustness --trials``.
MAX_MONTE_CARLO_RUNS = 10_000

#: ``panther bench NAME``.
BENCHMARKS: tuple[str, ...] = ("stand", "micp", "mpc", "hybrid", "sim", "maneuvers",
                               "startup", "monte-carlo")

#: ``panther plan r1 --terrain NAME`` (Chapter 4).
MICP_TERRAINS: tuple[str, ...] = ("parkour", "gap", "step_up")

#: ``panther plan r2 --terrain NAME`` (Section 4.4.5).
R2_TERRAINS: tuple[str, ...] = ("platform-forward", "platform-backward", "parkour")

#: ``panther plan hybrid --terrain NAME`` (Chapter 5).
HYBRID_TERRAINS: tuple[str, ...] = ("flat", "stairs_lrr", "gap", "stairs_lrl", "nine_jump")

#: ``panther plan r1 --solver NAME``: the mixed-integer back ends.
MIP_SOLVERS: tuple[str, ...] = ("auto", "bnb", "scip", "highs", "mosek", "gurobi")
