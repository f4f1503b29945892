# Learner: read-only unless marked dynamic (ros2 run dmp_learning learner --ros-args --params-file config/learner.yaml -p model:=demo.yaml)
/**:
  ros__parameters:
    model: ""                 # required: DMP model from `dmp-learning fit`
    robot: ""                 # "": the URDF on robot_description (saved in output); or wam7, a name, a .urdf/.xacro
    description_timeout: 30.0 # s to wait for robot_description when robot is ""
    task: circle              # circle (Sec. IV-B) | viapoint | track | external | package.module:Name
    task_params: ""           # the task's settings: "{timeout: 30.0}" here; on the command line timeout=30.0
    task_file: ""             # or a YAML file of them (task_params entries override the file's)
    strategy: standard        # standard | relevant | dual (Sec. II)
    n_explore: 5              # relevant directions M, or second-layer kernels, per DoF
    coordination: cmu         # none | cmu (Algorithm 1) | model (K_co stored by fit --coordination) | r
    optimizer: pi2            # pi2 (with cma: PI2-CMA) | pibb | cmaes (CMA-ES ignores eliteness, cma, decay)
    off_span: project         # weights outside span(K_co): project (Eq. 7, dropped) | keep (fixed offset)
    variance: 1.0             # initial exploration variance (the paper gives none for this task)
    eliteness: 10.0           # h in P = exp(-h S_hat) (the paper's 1/lambda)
    cma: true                 # PI2-CMA covariance adaptation, as the paper uses for this task
    decay: 0.995              # exploration decay gamma_e
    floor: -1.0               # minimum exploration variance; < 0: 1 % of variance
    eta: 20.0                 # CMU: drop the last column when sigma_1 / sigma_r > eta
    alpha: 0.5                # CMU: filter weight of the new excitation
    r_min: 1
    n_updates: 200            # the paper's Fig. 5
    n_rollouts: 10
    seed: 0
    output: learning_run      # resumed if it holds a checkpoint.npz
    workers: [auto]           # [auto]: every generator that announces itself; or node names, e.g. [/generator_1]
                              # (then the run starts once all of them are ready)
    # dynamic (ros2 param set /learner NAME VALUE while it runs):
    worker_timeout: 3.0       # s without an announcement before a worker counts as gone (its rollouts run elsewhere)
    rollout_timeout: 30.0     # s before a rollout is retried on another worker (robot: > approach + duration)
    max_in_flight: 2          # rollouts sent to one worker at a time (1 for a robot); a batch worker simulates
                              # those it holds as one batch (sim_learning.launch.py gives each its share of an update)
    max_attempts: 3
    no_worker_timeout: 60.0   # s without any worker before stopping (data saved)
    rollout_record: full      # what each rollout's record keeps: full | positions (velocities and accelerations
                              # recomputed on reading) | noise_free (only the noise-free rollouts' trajectories)
