"""papac-net: PAPAc, the pick-and-place agent of Lamb et al. (HAI '17), networked over Zenoh."""

__version__ = "0.1.0"
