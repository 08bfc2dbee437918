"""Many runs: sweeps (local, Ray), motion families, fault campaigns and the paper's reproduction plan."""
