//! aurl-learn: datasets, collection, features, training and evaluation. It speaks only
//! `aurl_gym`'s traits and never names a backend, so the same code drives the simulator and a
//! real UR10. Filled in by the collector, features and training issues.
