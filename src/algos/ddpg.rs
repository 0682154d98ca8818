//! ddpg
