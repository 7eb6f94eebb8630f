# Fig. 4 under the noise study's reading 'EG T=2 seq K=1 sequence_execution=first':
# of each chosen sequence only the first action is executed, then the sequences are
# judged again. At 10 seeds x 50,000 steps in rooms of 7 and 9 it prefers the noiseless
# left half where the default does not, and visits every cell, but the report's stuck
# check flags it: 0.41 of the visits in one cell of that half over the whole run, 0.47
# in the last fifth (reports/noise/verdicts/REPORT.md).
# python3 scripts/run_experiment.py --params-file config/state_noise_first_action.yaml
gridworld:
  ros__parameters:
    world: state_noise_room
    world_options: ''
    cell_size: 0.5
    max_free_cells: 100000
    map_topic: ''
    occupied_thresh: 0.65
    free_thresh: 0.196
    noise: ''
    lava_reset_after: 1
    seed: 0
model:
  ros__parameters:
    alpha: 0.01
    support: neighbours
    model_storage: auto
    wait_timeout: 10.0
empowerment:
  ros__parameters:
    model_storage: auto
    tolerance: 1.0e-10
    max_iterations: 10000
    stopping: gap
    warm_start: true
    tie_tolerance: 1.0e-08
    units: nats
    anticipate: true
    landscape_horizon: 1
    landscape_every: 0
    wait_timeout: 10.0
explorer:
  ros__parameters:
    criterion: eg
    horizon: 2
    objective: sequence
    samples: 10
    batches: 1
    gain_mode: oracle
    sequence_execution: first
    update: fresh_try_outs
    tie_tolerance: 1.0e-08
    tie_break: draw
    steps: 50000
    seed: 0
    exit_when_done: false
    progress_every: 100
    service_timeout: 30.0
    resend_after: 1.0
    max_backoff: 5.0
    max_attempts: 20
