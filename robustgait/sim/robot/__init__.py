"""A quadruped described once, from its MJCF: :mod:`.description` derives the joints,
actuators, torque limits, feet, standing pose and template numbers and checks them
(:mod:`.checks`); :mod:`.canonical` writes the scene the stack runs, in its own names."""
