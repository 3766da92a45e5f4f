//! The fake Go1.
