"""The placement bound (`uavrelay bound`): fewest relays on a candidate lattice, a Steiner tree for all."""
