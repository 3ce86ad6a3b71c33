"""The control laws and what surrounds them in the loop: the controllers, the altitude law, the
mixer, the flight envelope, the tick (``flight_controller``) and the gains (the estimator is
``fc.estimation``).
Pure math, no I/O."""
