//! Fuzzes the planner entry point: requests built in code from the bytes, planned simple,
//! proposed and optimised, every plan checked (see `fuzz/bodies.rs`).
#![no_main]
use libfuzzer_sys::fuzz_target;

#[path = "../bodies.rs"]
mod bodies;

fuzz_target!(|data: &[u8]| {
    bodies::planner(data);
});
