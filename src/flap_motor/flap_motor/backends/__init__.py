"""Motor backends: ``sim`` (SimMotor) and ``galil`` (GalilMotor), both MotorBackend."""
