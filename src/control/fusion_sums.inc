// The cell sums of fusion (fusion.cc, SumLaneCells), included once per instruction-set
// path (isa.h) with VSL_FUSION_FN the path's target attribute, as step_kernels.inc is:
// for every span in order, sum[k] += u and count[k] += 1 over its cells ka..kb, and, for a
// span that read a gap, ksum[k] += kq and kcount[k] += 1. A cell adds the spans in their
// order on every path (a wider vector only puts more cells into one instruction), so
// every path gives the same bits.
VSL_FUSION_FN void SumSpans(const FusionScratch::Span* __restrict spans, std::size_t n,
                            double* __restrict sum, double* __restrict count,
                            double* __restrict ksum, double* __restrict kcount) {
  for (std::size_t i = 0; i < n; ++i) {
    const double u = spans[i].u, kq = spans[i].kq;
    const std::size_t ka = spans[i].ka, kb = spans[i].kb;
    // One loop per pair of sums, so that they vectorize.
    for (std::size_t k = ka; k <= kb; ++k) {
      sum[k] += u;
      count[k] += 1.0;
    }
    if (spans[i].gaps) {
      for (std::size_t k = ka; k <= kb; ++k) {
        ksum[k] += kq;
        kcount[k] += 1.0;
      }
    }
  }
}
