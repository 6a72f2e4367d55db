"""nnref: neural reference compensation for sealed impedance force control."""
