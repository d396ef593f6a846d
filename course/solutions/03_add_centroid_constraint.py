def add_centroid_constraint(prog, b_k, p_xy, eps):
    """Add (12b), ||mean_i b_k[i] - p_xy|| <= eps, to the MathematicalProgram prog: b_k (N, 2) decision
    variables (m), p_xy (2,) m, eps m. Returns the constraint's binding (not graded)."""
    ### BEGIN SOLUTION
    c = b_k.sum(axis=0) / len(b_k) - p_xy  # the centroid's offset from p, (2,) expressions
    return prog.AddConstraint(c @ c <= eps**2)  # squared on both sides: smooth, the same set
    ### END SOLUTION
