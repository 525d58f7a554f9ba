"""Bridges to VR engines: PAPAc's side of the table sent out over OSC (``papac osc-out``)."""
