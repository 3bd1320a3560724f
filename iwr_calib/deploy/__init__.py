"""Using a calibration: exported robot models (URDF, config) and compensated commands."""
