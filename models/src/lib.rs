//! aurl-models: the burn modules of AuRL (the resnetish-18 encoder, BYOL projector and
//! predictor, the linear probe). Filled in by the training issue; the crate exists now so that
//! the workspace layout and its dependency direction (models depends on gym only) are fixed.
