//! What `primo eval` computes, as typed, serialisable results: how well a learned type
//! represents its demonstrations ([`representation`], the paper's Table 1), the joining
//! protocol of the paper's Table 2 ([`joining`]) and plans judged against the recorded human
//! ([`replay`]), closed-loop drives judged on their executed trajectories ([`drive`]), and
//! CommonRoad planning problems planned and judged (`commonroad`, with the `import` feature).

#[cfg(feature = "import")]
pub mod commonroad;
pub mod drive;
pub mod joining;
pub mod replay;
pub mod representation;
