"""Readers and writers: meshes, RigNet rig txt, TGF, BVH, glTF, tracking JSON."""
