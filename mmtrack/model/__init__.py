"""Layer 2, robot and world models: the arm models (`arms`: the offline Panda and UR5), the formation, obstacle shapes,
the grasp, the team's
plant, its initial configuration, proximity queries and the arm's reach band."""
