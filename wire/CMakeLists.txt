# wire: the simulated GPIO wire's datagram format (trigger_wire.h), the one
# definition both of its ends include: acquisition/sim (the trigger line and the
# strobe input) and hw_sim/camera (the camera's Line1 and strobe output).
# Header only, no dependencies.
blurmatch_add_library(wire HEADERS trigger_wire.h)
