# The study's stages (python -m bench.study --stages NAME ...), one Hydra multirun each, in the order --help
# lists them. Per stage (bench/study/stages.py's Stage says each field):
#   title      the heading of its generated section, study-<stage>
#   overrides  the sweep's overrides of `python -m uav_rl.train -m` (key=a,b sweeps over a and b)
#   report     how the section is made: table | generalist | paper_paths | suites | reward
#   suites     report: suites only: the suites each run's best.pt is flown on
#   table2     a reproduction stage whose rows join the Table-2 section, under this label
#   trajectories, per_seed   the section shows seed-0 evaluation paths / one row per run (default: no / yes)

defaults:
  title: >-
    PPO and FD-PPO with our defaults on the three maps, 5 seeds, 100k frames
  report: table
  table2: defaults
  trajectories: true
  overrides:
    - env=simple,mixed,dense
    - algo=ppo,fdppo
    - seed=0,1,2,3,4

paper:
  title: >-
    the paper presets (paper observation, the template's hyper-parameters, 300k frames), 5 seeds
  report: table
  table2: paper preset
  overrides:
    - experiment=paper_ppo,paper_fdppo
    - env=simple,mixed,dense
    - seed=0,1,2,3,4

ablation:
  title: >-
    FD-PPO on mixed: k x segment weights x critic, 3 seeds, 65k frames
  report: table
  per_seed: false  # 54 groups: the group table says it
  overrides:
    - env=mixed
    - algo=fdppo
    - algo.fd.k=2,3,4
    - algo.fd.weights=geometric,uniform,sqrt
    - algo.fd.critic_heads=shared,per_segment
    - seed=0,1,2
    - total_frames=65536

generalist:
  title: >-
    the generalist: FD-PPO on random maps (sensor vs + geodesic cue x geodesic shaping), 3 seeds, 300k
    frames, flown on the held-out suite
  report: generalist
  overrides:
    - env=random
    - env.geodesic.patch=0
    - env.reward.a=10
    - env.reward.d_obs=10
    - env.observation=sensor,sensor_geodesic
    - env.reward.shaping=none,geodesic
    - env.geodesic.inflation=5
    - env.geodesic.inflation_speed=0.25
    - seed=0,1,2
    - total_frames=300000
    - eval.episodes=100
    - eval.interval_frames=32768

generalist_cue:
  title: >-
    the geodesic cue with a 10-15 m no-go margin: FD-PPO on random maps (sensor_geodesic, inflation 10 / 15
    m at front speed 0.1 x geodesic shaping), 5 seeds, 300k frames, flown on the held-out suite
  report: generalist
  overrides:
    - env=random
    - env.geodesic.patch=0
    - env.reward.a=10
    - env.reward.d_obs=10
    - env.observation=sensor_geodesic
    - env.geodesic.inflation=10,15
    - env.geodesic.inflation_speed=0.1
    - env.reward.shaping=none,geodesic
    - seed=0,1,2,3,4
    - total_frames=300000
    - eval.episodes=100
    - eval.interval_frames=32768

generalist_long:
  title: >-
    the generalist default (sensor_geodesic, 10 m margin, geodesic shaping) trained longer: FD-PPO on random
    maps, 5 seeds, 1M frames, flown on the held-out suite
  report: generalist
  overrides:
    - env=random
    - env.geodesic.patch=0
    - env.reward.a=10
    - env.reward.d_obs=10
    - seed=0,1,2,3,4
    - total_frames=1000000
    - eval.episodes=200
    - eval.interval_frames=65536

generalist_capacity:
  title: >-
    what the generalist sees and holds: the env=random default with 16 or 32 rays x 64x64 or 128x128
    networks, 5 seeds, 300k frames, flown on the held-out suite
  report: generalist
  overrides:
    - env=random
    - env.geodesic.patch=0
    - env.reward.a=10
    - env.reward.d_obs=10
    - env.n_rays=16,32
    - algo.hidden_sizes=[64,64],[128,128]
    - seed=0,1,2,3,4
    - total_frames=300000
    - eval.episodes=100
    - eval.interval_frames=32768

generalist_length:
  title: >-
    a charge per decision (path length, not in the paper): the env=random default with reward.step_cost 0 /
    -0.25 / -1, 5 seeds, 300k frames, flown on the held-out suite
  report: generalist
  overrides:
    - env=random
    - env.geodesic.patch=0
    - env.reward.a=10
    - env.reward.d_obs=10
    - env.reward.step_cost=0,-0.25,-1
    - seed=0,1,2,3,4
    - total_frames=300000
    - eval.episodes=100
    - eval.interval_frames=32768

generalist_curriculum:
  title: >-
    a curriculum on obstacle count: the env=random default without and with env.curriculum (counts from a
    quarter of each range, up a quarter whenever 90 % of 512 training episodes succeed), 5 seeds, 300k
    frames, flown on the held-out suite
  report: generalist
  overrides:
    - env=random
    - env.geodesic.patch=0
    - env.reward.a=10
    - env.reward.d_obs=10
    - env.curriculum.enabled=false,true
    - seed=0,1,2,3,4
    - total_frames=300000
    - eval.episodes=100
    - eval.interval_frames=32768

generalist_patch:
  title: >-
    the way ahead: the env=random default observing the field's slope on a 5 x 5 or 7 x 7 patch around the
    UAV (15 m apart, body frame) or not, 5 seeds, 300k frames, flown on the held-out suite
  report: generalist
  overrides:
    - env=random
    - env.reward.a=10
    - env.reward.d_obs=10
    - env.geodesic.patch=0,5,7
    - seed=0,1,2,3,4
    - total_frames=300000
    - eval.episodes=100
    - eval.interval_frames=32768

generalist_orbit:
  title: >-
    without eq. (14)'s a / d1, which pays every step spent near the goal: the env=random default with
    env.reward.a=0, without and with the 5 x 5 patch, 5 seeds, 300k frames, flown on the held-out suite
  report: generalist
  overrides:
    - env=random
    - env.reward.a=0
    - env.reward.d_obs=10
    - env.geodesic.patch=0,5
    - seed=0,1,2,3,4
    - total_frames=300000
    - eval.episodes=100
    - eval.interval_frames=32768

generalist_wide:
  title: >-
    the shipped recipe (the 5 x 5 patch, a = 0) with 32 rays and 128x128 networks, 5 seeds, 300k frames,
    flown on the held-out suite
  report: generalist
  overrides:
    - env=random
    - env.reward.d_obs=10
    - env.n_rays=32
    - algo.hidden_sizes=[128,128]
    - seed=0,1,2,3,4
    - total_frames=300000
    - eval.episodes=100
    - eval.interval_frames=32768

generalist_berth:
  title: >-
    a narrower berth: the shipped recipe with eq. (11)'s near-obstacle threshold d_obs at 5 m (not 10), and
    the field's 10 m slow margin or a 5 m one, 5 seeds, 300k frames, flown on the held-out suite
  report: generalist
  overrides:
    - env=random
    - env.reward.d_obs=5
    - env.geodesic.inflation=10,5
    - seed=0,1,2,3,4
    - total_frames=300000
    - eval.episodes=100
    - eval.interval_frames=32768

generalist_near:
  title: >-
    closer still: the shipped recipe with eq. (11)'s near-obstacle threshold d_obs at 2.5 m or 1 m, 5 seeds,
    300k frames, flown on the held-out suite
  report: generalist
  overrides:
    - env=random
    - env.reward.d_obs=2.5,1
    - seed=0,1,2,3,4
    - total_frames=300000
    - eval.episodes=100
    - eval.interval_frames=32768

generalist_berth_long:
  title: >-
    the 5 m berth trained twice as long: the shipped recipe with d_obs 5, 5 seeds, 600k frames, flown on the
    held-out suite
  report: generalist
  overrides:
    - env=random
    - env.reward.d_obs=5
    - seed=0,1,2,3,4
    - total_frames=600000
    - eval.episodes=100
    - eval.interval_frames=32768

generalist_charge:
  title: >-
    a charge per decision on top of the 5 m berth: the shipped recipe with reward.step_cost -0.5 or -1, 5
    seeds, 300k frames, flown on the held-out suite
  report: generalist
  overrides:
    - env=random
    - env.reward.d_obs=5
    - env.reward.step_cost=-0.5,-1
    - seed=0,1,2,3,4
    - total_frames=300000
    - eval.episodes=100
    - eval.interval_frames=32768

generalist_charge_more:
  title: >-
    a larger charge per decision on top of the 5 m berth: the shipped recipe with reward.step_cost -2 or -3,
    5 seeds, 300k frames, flown on the held-out suite
  report: generalist
  overrides:
    - env=random
    - env.reward.d_obs=5
    - env.reward.step_cost=-2,-3
    - seed=0,1,2,3,4
    - total_frames=300000
    - eval.episodes=100
    - eval.interval_frames=32768

generalist_eval:
  title: >-
    a harder choice of best.pt: the shipped recipe with 400 evaluation episodes (not 100) at each
    evaluation, 5 seeds, 300k frames, flown on the held-out suite
  report: generalist
  overrides:
    - env=random
    - env.reward.d_obs=5
    - eval.episodes=400
    - seed=0,1,2,3,4
    - total_frames=300000
    - eval.interval_frames=32768

generalist_shielded:
  title: >-
    trained inside the shield: the shipped recipe with a charge of 2 or 4 per decision, the training env
    flying the lookahead shield's yaw rate (shield=true), 5 seeds, 300k frames, flown inside the shield on
    the held-out suite
  report: generalist
  overrides:
    - env=random
    - env.reward.d_obs=5
    - shield=true
    - env.reward.step_cost=-2,-4
    - seed=0,1,2,3,4
    - total_frames=300000
    - eval.episodes=100
    - eval.interval_frames=32768

generalist_shielded_berth:
  title: >-
    a tighter field inside the shield: trained inside the shield with a charge of 2 per decision and the
    field's slow margin at 7.5 or 5 m (not 10), 5 seeds, 300k frames, flown inside the shield on the
    held-out suite
  report: generalist
  overrides:
    - env=random
    - env.reward.d_obs=5
    - shield=true
    - env.reward.step_cost=-2
    - env.geodesic.inflation=7.5,5
    - seed=0,1,2,3,4
    - total_frames=300000
    - eval.episodes=100
    - eval.interval_frames=32768

generalist_shielded_fine:
  title: >-
    a finer field inside the shield: trained inside the shield with a charge of 2 per decision and the field
    marched on 5 m cells (not 10) with its slow margin at 5 or 7.5 m, 5 seeds, 300k frames, flown inside the
    shield on the held-out suite
  report: generalist
  overrides:
    - env=random
    - env.reward.d_obs=5
    - shield=true
    - env.reward.step_cost=-2
    - env.geodesic.resolution=5
    - env.geodesic.inflation=5,7.5
    - seed=0,1,2,3,4
    - total_frames=300000
    - eval.episodes=100
    - eval.interval_frames=32768

generalist_shielded_finer:
  title: >-
    a finer field, a lighter margin: trained inside the shield with a charge of 2 per decision and the field
    on 5 m cells with its front slowing to 0.25 (not 0.1) within 2.5 or 5 m of an obstacle, 5 seeds, 300k
    frames, flown inside the shield on the held-out suite
  report: generalist
  overrides:
    - env=random
    - env.reward.d_obs=5
    - shield=true
    - env.reward.step_cost=-2
    - env.geodesic.resolution=5
    - env.geodesic.inflation=2.5,5
    - env.geodesic.inflation_speed=0.25
    - seed=0,1,2,3,4
    - total_frames=300000
    - eval.episodes=100
    - eval.interval_frames=32768

generalist_shielded_lightest:
  title: >-
    lighter still: the shipped recipe (inside the shield, a charge of 2 per decision, the field on 5 m
    cells, a 2.5 m margin) with the field's front at 0.5 or 1 (no slowdown near obstacles) instead of 0.25,
    5 seeds, 300k frames, flown inside the shield on the held-out suite
  report: generalist
  overrides:
    - env=random
    - env.reward.d_obs=5
    - shield=true
    - env.reward.step_cost=-2
    - env.geodesic.resolution=5
    - env.geodesic.inflation=2.5
    - env.geodesic.inflation_speed=0.5,1
    - seed=0,1,2,3,4
    - total_frames=300000
    - eval.episodes=100
    - eval.interval_frames=32768

generalist_shielded_long:
  title: >-
    twice as long: the shipped recipe (inside the shield, a charge of 2 per decision, the field on 5 m
    cells, front 0.25 within 2.5 m) trained for 600k frames, 3 seeds (a first look, not a 5-seed
    comparison), flown inside the shield on the held-out suite
  report: generalist
  overrides:
    - env=random
    - env.reward.d_obs=5
    - shield=true
    - env.reward.step_cost=-2
    - env.geodesic.resolution=5
    - env.geodesic.inflation=2.5
    - env.geodesic.inflation_speed=0.25
    - seed=0,1,2
    - total_frames=600000
    - eval.episodes=100
    - eval.interval_frames=32768

generalist_shielded_finest:
  title: >-
    the finest field: the shipped recipe (inside the shield, a charge of 2 per decision, front 0.25 within
    2.5 m of an obstacle) with the field marched on 2.5 m cells (not 5), 5 seeds, 300k frames, flown inside
    the shield on the held-out suite
  report: generalist
  overrides:
    - env=random
    - env.reward.d_obs=5
    - shield=true
    - env.reward.step_cost=-2
    - env.geodesic.resolution=2.5
    - env.geodesic.inflation=2.5
    - env.geodesic.inflation_speed=0.25
    - seed=0,1,2,3,4
    - total_frames=300000
    - eval.episodes=100
    - eval.interval_frames=32768

paper_paths:
  title: >-
    path optimality on the paper maps: FD-PPO per map with the paper's reward, the sensor observation vs +
    the geodesic cue (default field: 5 m margin at front speed 0.25), 5 seeds, 200k frames, flown against
    hybrid A* from the same headings
  report: paper_paths
  overrides:
    - env=mixed,dense
    - env.observation=sensor,sensor_geodesic
    - seed=0,1,2,3,4
    - total_frames=200000

paper_paths_shaping:
  title: >-
    path optimality on the paper maps, options beyond the paper's reward: FD-PPO per map with the geodesic
    cue and geodesic shaping, the near-obstacle penalty kept (-1) or off (0), 5 seeds, 200k frames, flown
    against hybrid A* from the same headings
  report: paper_paths
  overrides:
    - env=mixed,dense
    - env.observation=sensor_geodesic
    - env.reward.shaping=geodesic
    - env.reward.near_obstacle=-1,0
    - seed=0,1,2,3,4
    - total_frames=200000

paper_paths_length:
  title: >-
    path optimality on the paper maps with a charge per decision (not in the paper): FD-PPO per map with the
    geodesic cue, geodesic shaping and reward.step_cost -0.25 or -1, 5 seeds, 200k frames, flown against
    hybrid A* from the same headings
  report: paper_paths
  overrides:
    - env=mixed,dense
    - env.observation=sensor_geodesic
    - env.reward.shaping=geodesic
    - env.reward.step_cost=-0.25,-1
    - seed=0,1,2,3,4
    - total_frames=200000

paper_paths_length_dense:
  title: >-
    a larger charge per decision on dense: FD-PPO with the geodesic cue, geodesic shaping and
    reward.step_cost -1.5, -2 or -2.5, 5 seeds, 200k frames, flown against hybrid A* from the same headings
  report: paper_paths
  overrides:
    - env=dense
    - env.observation=sensor_geodesic
    - env.reward.shaping=geodesic
    - env.reward.step_cost=-1.5,-2,-2.5
    - seed=0,1,2,3,4
    - total_frames=200000

paper_paths_shielded:
  title: >-
    path optimality on the paper maps, trained inside the shield: FD-PPO per map with the paper's reward and
    the geodesic cue, the training env flying the lookahead shield's yaw rate (shield=true), 5 seeds, 200k
    frames, flown inside the shield against hybrid A* from the same headings
  report: paper_paths
  overrides:
    - env=mixed,dense
    - env.observation=sensor_geodesic
    - shield=true
    - seed=0,1,2,3,4
    - total_frames=200000

moving:
  title: >-
    PPO and FD-PPO on the paper maps with four patrols each (sensor + the 4 nearest patrols), 5 seeds, 100k
    frames
  report: table
  overrides:
    - env=mixed_moving,dense_moving
    - algo=ppo,fdppo
    - seed=0,1,2,3,4

generalist_moving:
  title: >-
    the generalist with patrols in its curriculum: FD-PPO on random maps with 0-4 patrols (sensor + 4
    nearest patrols, geodesic shaping), 3 seeds, 300k frames, flown on the held-out, moving and paper suites
  report: suites
  suites: [heldout, moving, paper]
  overrides:
    - env=random
    - env.geodesic.patch=0
    - env.reward.a=10
    - env.reward.d_obs=10
    - env.observation=sensor
    - env.random.num_moving=[0,4]
    - env.observed_moving=4
    - env.reward.shaping=geodesic
    - env.geodesic.inflation=5
    - env.geodesic.inflation_speed=0.25
    - seed=0,1,2
    - total_frames=300000
    - eval.episodes=100
    - eval.interval_frames=32768

reward_scale:
  title: >-
    reward scale: PPO (plain, standardised returns, symlog, PopArt) and FD-PPO (sqrt, uniform, per-segment
    normalised) on mixed with every reward term x 0.1 / 1 / 10 / 100, 5 seeds, 100k frames (128 envs,
    minibatch 512)
  report: reward
  overrides:
    - env=mixed
    - algo=ppo,ppo_returns,ppo_symlog,ppo_popart,fdppo,fdppo_uniform,fdppo_normalized
    - env.reward.scale=0.1,1,10,100
    - seed=0,1,2,3,4
    - algo.minibatch_size=512

reward_bonus:
  title: >-
    goal bonus: the same seven learners on mixed with a goal bonus of 100 / 1000 (default 10), 5 seeds, 100k
    frames (128 envs, minibatch 512)
  report: reward
  overrides:
    - env=mixed
    - algo=ppo,ppo_returns,ppo_symlog,ppo_popart,fdppo,fdppo_uniform,fdppo_normalized
    - env.reward.goal_bonus=100,1000
    - seed=0,1,2,3,4
    - algo.minibatch_size=512

update_size:
  title: >-
    the update at the size the machine likes (issue #34): FD-PPO and PPO on mixed with minibatches of 256 / 512 /
    1024 frames x 4 / 10 epochs per 2048-frame batch, 5 seeds, 100k frames (frames to 97.5 % and final success;
    wall time: bench.perf.time_to_solve --variant, one run at a time)
  report: table
  overrides:
    - env=mixed
    - algo=fdppo,ppo
    - algo.minibatch_size=256,512,1024
    - algo.epochs=4,10
    - seed=0,1,2,3,4
