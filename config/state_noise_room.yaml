# Paper experiment 'state_noise_room': Fig. 4: left half noiseless, right half noise 0.1 to 0.4 (Appendix B objective).
# Its EG T=2 sequence explorer; compare with --criterion ig (or pe, novelty, random).
# python3 scripts/run_experiment.py --params-file config/state_noise_room.yaml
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
    sequence_execution: whole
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
