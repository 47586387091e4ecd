//! The free-time hammer law (written separately).
