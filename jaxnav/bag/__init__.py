"""rosbag tools (ROS 1 ``.bag`` files and ROS 2 bag folders, through ``rosbags``: the
``[ros]`` extra; no ROS installation needed)::

    python -m jaxnav.bag metrics BAG [--odom /odom] [--scan /scan] [--map map.yaml]
    python -m jaxnav.bag failures BAG [--config train.yaml] [--out failures.npz]
    python -m jaxnav.bag replay BAG --policy policy.npz [--cmd /cmd_vel] [--plot r.png]
    python -m jaxnav.bag record-sim OUT.bag --policy policy.npz [--seed 0]

``metrics`` scores a bag with the evaluation's own metric functions
(:mod:`jaxnav.bag.metrics`); ``failures`` writes the last second before each near miss
as fragile states for the failure bank (:mod:`jaxnav.bag.failures`); ``replay`` runs a
policy open-loop on the bag (:mod:`jaxnav.bag.replay`); ``record-sim`` writes a simulated
episode as a bag (:mod:`jaxnav.bag.record`).
"""
