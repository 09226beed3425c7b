//! idvd
