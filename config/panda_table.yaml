# A table under the Panda's flange, for contact in forward simulations and armdyn_sim.
#
# An overlay: give it after config/panda.yaml (a later --params-file overrides an
# earlier one), e.g.
#   armdyn_sim --ros-args --params-file config/panda.yaml --params-file config/panda_table.yaml
# The table is a plane 0.59 m above the base (panda_link0), horizontal (normal +z,
# into free space above it), Coulomb mu = 0.5 (a dry steel/wood-like contact; an
# illustrative value, not a measured one). In Franka's ready pose
# q = [0, -pi/4, 0, -3pi/4, 0, pi/2, pi/4] the flange origin is 0.5903 m above
# the base, 0.28 mm above the table, pointing down. The touching point is the
# flange origin (panda_link8); with a tool, add a fixed link at its tip to the
# URDF and name it in contact.frames.
/**:
  ros__parameters:
    contact:
      surfaces: [table]
      frames: [panda_link8]
      table:
        point: [0.3, 0.0, 0.59]        # m, base frame: any point of the plane
        normal: [0.0, 0.0, 1.0]        # into free space (normalised by the node)
        friction: 0.5                  # Coulomb mu
