# Parameters of `star-replay` (node star_teleop_replay) and their defaults, written by
# scripts/write_params.py from what the node declares. Use: star-replay --ros-args
# --params-file config/params/replay.yaml (edit a copy); -p NAME:=VALUE after it wins.
star_teleop_replay:
  ros__parameters:
    config_file: ''                                  # teleop.yaml for the generated session and the paddle buttons
    delay_s: 1.0                                     # wait this long before playing (DDS discovery)
    duration_s: 12.0                                 # length of a generated session
    engage: true                                     # set the glove node's 'engaged' true before playing; engage presses masked
    glove_node: star_glove_teleop                    # the glove node that 'engage' engages
    loop: false                                      # replay again and again (else the node exits when done)
    mcap_path: ''                                    # MCAP to replay glove/tracker/paddle streams from (or set motion)
    motion: ''                                       # 'session': publish a generated session instead of a file
    rate_hz: 60.0                                    # glove/tracker rate of a generated session
    restamp: true                                    # rewrite header stamps to the publish time
    speed: 1.0                                       # playback speed factor
    topics.glove.left: /glove/left/joint_states      # topic of contract stream glove.left
    topics.glove.right: /glove/right/joint_states    # topic of contract stream glove.right
    topics.paddle: /teleop/paddle                    # topic of contract stream paddle
    topics.tracker.left: /tracker/left/pose          # topic of contract stream tracker.left
    topics.tracker.right: /tracker/right/pose        # topic of contract stream tracker.right
    use_sim_time: false                              # follow /clock (sim time) instead of the wall clock
    wait_for_subscribers_s: 10.0                     # then wait at most this long for a subscriber on every stream
