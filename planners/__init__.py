"""Global planners that stitch the learned steering policy into kinodynamic plans."""
