"""The motion library: clean smpl24 clips from BVH mocap and from the procedural generator."""
