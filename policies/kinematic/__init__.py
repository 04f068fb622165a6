"""The paper's pure kinematic simulation: staged robot motion along a centroid plan."""
