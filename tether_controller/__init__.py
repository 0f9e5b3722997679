"""tether_controller: the centre-manifold tension law (Ji & Gao 1993) and its node."""
