//! What `primo eval` computes, as typed, serialisable results: how well a learned type
//! represents its demonstrations ([`representation`], the paper's Table 1), the joining
//! protocol of the paper's Table 2 (`joining`) and plans judged against the recorded human
//! ([`replay`]).

pub mod replay;
pub mod representation;
