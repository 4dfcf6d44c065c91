//! MCAP recorder (in progress).
