"""Running ``wbc`` controllers on a real robot: the Franka bridge (:mod:`.franka`), the protocol simulator (:mod:`.simulator`)."""
