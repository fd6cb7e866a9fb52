"""The defaults a user meets, in one place: each command-line option, each keyword of
:mod:`tdo_mj.apps.service` and each application's parameter that a user can leave out reads
its default from here (the CLI's help prints them from here too). Plain values only, so the
command line's parser imports this without loading the library."""

# where results go
OUT = "logs"  # tdo-mj run / sweep: one folder per scenario or sweep inside it
COMPARE_OUT = "logs/compare"
GOLDEN_OUT = "logs/golden"
REPORT_OUT = "docs/reproduction"

# runs
DURATION_SCALE = 1.0  # report / sweep: each scenario run for this × its duration
EXECUTOR = "local"  # sweep: batches in this process (or "ray")
THREADS = 0  # MuJoCo batch threads (0: all CPUs)

# tdo-mj check-model
CHECK_STATES = 200  # random states the equations are compared with MuJoCo at
CHECK_SEED = 0

# recordings
POSE_RATE = 50.0  # Hz: the robot's pose in the Rerun recording
GOLDEN_DECIMATE = 10  # a golden trace keeps every N-th tick
GOLDEN_WORKERS = 2  # processes that rerun a golden's variants under perturbation

# tdo-mj tune (docs/theory.md §13)
TUNE_BUDGET = 800  # linearisations (≈ 70 ms each on the arm)
TUNE_MODEL_SCALES = (0.7, 1.0, 1.3)  # the controller's model, scaled
TUNE_VERIFY = 3  # candidates simulated to verify
TUNE_POSES = ("start", "path", "target")  # where each candidate is linearised

# tdo-mj tune --goals (docs/theory.md §17.4)
GOALS_SEED = 0
GOALS_POPULATION = 12  # members per generation (× the dimension, at least 16)
GOALS_GENERATIONS = 12
GOALS_MARGIN = 0.0  # the certified margin 1 − (ρ + error) a design must keep
