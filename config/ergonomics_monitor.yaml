# Parameters of the ergonomics_monitor node (dula_deba_ros/nodes/ergonomics_monitor.py).
#   ros2 run dula_deba_ros ergonomics_monitor --ros-args \
#     --params-file $(ros2 pkg prefix dula_deba_ros)/share/dula_deba_ros/config/ergonomics_monitor.yaml
# Doubles must be written with a decimal point (5.0, not 5): ROS 2 parameters are typed.
ergonomics_monitor:
  ros__parameters:
    # Task parameters (spec section 5): what the joint angles cannot show.
    task:
      shoulder_raised: false
      arm_supported: false
      load_kg: 0.0
      shock: false
      legs_supported: true
      trunk_supported: false
      muscle_use: false
      load_mode: intermittent      # intermittent | static | repeated
      force_rule: worksheet        # worksheet | paper (RULA 1993)
      legs: bilateral              # bilateral | walking | sitting | unilateral (REBA)
      coupling: 0                  # REBA: 0 good, 1 fair, 2 poor, 3 unacceptable
      activity_static: false
      activity_repeated: false
      activity_rapid: false
    # Thresholds (spec section 2), degrees.
    thresholds:
      abduction_deg: 30.0
      arm_rotation_deg: 45.0
      wrist_deviation_deg: 10.0
      wrist_twist_deg: 45.0
      neck_twist_deg: 10.0
      neck_side_bend_deg: 10.0
      trunk_twist_deg: 10.0
      trunk_side_bend_deg: 10.0
      trunk_upright_deg: 5.0
      wrist_neutral_deg: 5.0
      neck_extension_deg: 5.0
    methods: [rula, reba, dula, deba]
    side: worse                    # worse | right | left: the side on the score topics
    dula_model: ''                 # empty: the installed share/dula_deba_ros/models/dula.pt
    deba_model: ''
    gradient_temperature_deg: 2.0  # 0: the models' own gradients
    # neutral_joints: [neck_rotation]   # joints a message may omit (taken as 0)
    qos_depth: 1000
    frame_id: world
    human_height_m: 1.75
    markers: true
    markers_max_rate_hz: 30.0      # 0: a marker array for every message
    arrow_scale_m: 0.05
    arrow_max_length_m: 0.3
    error_throttle_s: 1.0
    lazy_publishing: true          # skip topics without subscribers (checked 5 times a second)
    assessment_as_cdr: true        # the assessment as CDR bytes written directly (checked at start)
