// MIS weights. Twin of src/base/sampling/mis.rs. Called only from the NEE branch and the
// emitter-hit branch of the integrator.

// Weight of the strategy with density pdf_this against pdf_other (per steradian, light
// selection included). Never NaN: ∞ → 1, other ∞ → 0, zero → 0.
float mis_weight(float pdf_this, float pdf_other) {
    if (isinf(pdf_this)) return 1.0;
    if (isinf(pdf_other) || !(pdf_this > 0.0)) return 0.0;
    float a, b;
    if (frame.mis_heuristic == MIS_HEURISTIC_BALANCE) { a = pdf_this; b = max(pdf_other, 0.0); }
    else { a = pdf_this * pdf_this; b = pdf_other * pdf_other; }
    float w = a / (a + b);
    return (isnan(w) || isinf(w)) ? 1.0 : w;
}
