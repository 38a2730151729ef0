/* Pinocchio's own code generation, the "codegen" peer of bench/perf.py.
 *
 * Built once (perf.py keeps it in its work folder) with -DPINCG_WITH_<ALGO> for each of
 * RNEA, CRBA, ABA, RNEA_DERIVATIVES and ABA_DERIVATIVES, the CodeGen classes it compiles
 * in (perf.py builds all five in one program, and falls back to one program per class if
 * that fails, so that a class that does not build only leaves its own function out).
 * It loads a robot's model as perf.py serialized it (double), lets each CodeGen class
 * tape its algorithm on CppAD::AD<CppAD::cg::CG<double>> (the class casts the model
 * itself, `model.cast<ADScalar>()`), and writes the C source of the taped function's
 * zero-order forward pass through CppADCodeGen: DIR/<algo>/pincg_<algo>_forward_zero.c,
 * defining
 *
 *   void pincg_<algo>_forward_zero(double const *const *in, double *const *out,
 *                                  struct LangCAtomicFun atomicFun);
 *
 * with in[0] = [q (nq); v (nv); a or tau (nv)] (crba: q) and out[0] the CodeGen class's
 * output (rnea: tau; crba: the upper triangle of M row by row, WORLD convention; aba: ddq,
 * WORLD convention; the derivatives: the three nv x nv partials, row-major, one after
 * the other). perf.py compiles that file with gcc -O2 -std=c99, as it compiles ours.
 *
 * Build flags that matter: -DBOOST_FUSION_INVOKE_MAX_ARITY=12 (from Pinocchio's CMake
 * config; without it the 7-argument joint visitors of rnea and its derivatives do not
 * compile for a scalar that libpinocchio_default does not instantiate) and -lcppad_lib.
 *
 * Usage: pincg_gen MODEL.bin DIR ALGO...  (ALGO: rnea crba aba rnea_derivatives
 * aba_derivatives); prints "ALGO SECONDS" per algorithm (taping and writing C).
 */
#include <pinocchio/codegen/cppadcg-algo.hpp>
#include <pinocchio/serialization.hpp>

#include <chrono>
#include <cstdio>
#include <string>

/* Tapes one CodeGen class's algorithm and writes its C; returns the seconds it took. */
template <class Generator>
static double generate(const pinocchio::Model &model, const std::string &name,
                       const std::string &dir) {
  const auto t0 = std::chrono::steady_clock::now();
  Generator gen(model, "pincg_" + name);
  gen.initLib();  // tapes the algorithm (buildMap) and sets up the C source generator
  CppAD::cg::ModelCSourceGen<double> &source = gen.codeGenerator();
  source.setCreateForwardZero(true);
  source.setCreateJacobian(false);  // CodeGenRNEA and CodeGenABA would also emit dY/dX
  CppAD::cg::ModelLibraryCSourceGen<double> library(source);
  // ModelLibraryCSourceGen::saveSources does not compile in CppADCodeGen 2.4.3 (it calls
  // ModelCSourceGen::getSources() without the two arguments the header declares); the
  // processor below is the library's working path to the same files.
  CppAD::cg::SaveFilesModelLibraryProcessor<double>::saveLibrarySourcesTo(library,
                                                                          dir + "/" + name);
  const auto t1 = std::chrono::steady_clock::now();
  return std::chrono::duration<double>(t1 - t0).count();
}

int main(int argc, char **argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: %s MODEL.bin DIR ALGO...\n", argv[0]);
    return 2;
  }
  pinocchio::Model model;
  model.loadFromBinary(argv[1]);
  const std::string dir = argv[2];
  for (int k = 3; k < argc; ++k) {
    const std::string name = argv[k];
    double seconds = -1.0;
#ifdef PINCG_WITH_RNEA
    if (name == "rnea") seconds = generate<pinocchio::CodeGenRNEA<double>>(model, name, dir);
#endif
#ifdef PINCG_WITH_CRBA
    if (name == "crba") seconds = generate<pinocchio::CodeGenCRBA<double>>(model, name, dir);
#endif
#ifdef PINCG_WITH_ABA
    if (name == "aba") seconds = generate<pinocchio::CodeGenABA<double>>(model, name, dir);
#endif
#ifdef PINCG_WITH_RNEA_DERIVATIVES
    if (name == "rnea_derivatives")
      seconds = generate<pinocchio::CodeGenRNEADerivatives<double>>(model, name, dir);
#endif
#ifdef PINCG_WITH_ABA_DERIVATIVES
    if (name == "aba_derivatives")
      seconds = generate<pinocchio::CodeGenABADerivatives<double>>(model, name, dir);
#endif
    if (seconds < 0.0) {
      std::fprintf(stderr, "%s: not compiled into this program\n", name.c_str());
      return 2;
    }
    std::printf("%s %.6f\n", name.c_str(), seconds);
  }
  return 0;
}
