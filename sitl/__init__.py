"""The simulated plant: rigid body, rotors and drag (Eq. 3-5) at a fixed step, and the in-process
lockstep runner that joins one plant to one flight-controller tick with no network."""
