//! 2D shapes shared by meshes, colliders and the grasp search.
