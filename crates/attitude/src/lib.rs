//! attitude
