//! spinup-tutor: a terminal tutor for deep reinforcement learning.
pub mod algos;
pub mod cli;
pub mod config;
pub mod doctor;
pub mod env;
pub mod grade;
pub mod lessons;
pub mod logx;
pub mod math;
pub mod nn;
pub mod paths;
pub mod plot;
pub mod run;
pub mod text;
pub mod tryit;
pub mod tui;
