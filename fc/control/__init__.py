"""The control laws and what surrounds them in the loop: the controllers, the altitude law, the
mixer, the flight envelope, the estimator, the tick (``flight_controller``) and the gains.
Pure math, no I/O."""
