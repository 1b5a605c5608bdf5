//! The `fds-gpu` command line, apart from `main`'s parse and dispatch: the arguments
//! ([`args`]), running and resuming a simulation ([`run`]), the tables of `mesh-info` and
//! `verify` ([`report`]) and the studies ([`study`]).

pub mod args;
pub mod report;
pub mod run;
pub mod study;
