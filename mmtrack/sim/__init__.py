"""Layer 6, simulation (paper Sections 3.4, 4): eq_passage:control, the station, the multi-rate closed loop,
contacts, holding still, one arm for the control analysis, Meshcat on localhost."""
