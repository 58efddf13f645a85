#include "sdp/internal/sdpa_format.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>

#include <Eigen/Eigenvalues>

#include "core/error.h"
#include "core/io.h"
#include "sdp/internal/linear_elimination.h"

namespace rcvs::sdp::internal {
namespace {

std::string Quote(const std::string& s) { return "'" + s + "'"; }

std::string Num(double v) { return FormatShort(v, 17); }

// One line for a file comment: no newlines inside.
std::string OneLine(std::string s) {
  std::replace(s.begin(), s.end(), '\n', ' ');
  std::replace(s.begin(), s.end(), '\r', ' ');
  return s;
}

// An affine expression in the reduced variables z, plus the size of what was summed into its
// constant (to judge "zero" for constant constraints relative to rounding).
struct Reduced {
  double constant = 0.0;
  double magnitude = 0.0;
  std::vector<std::pair<int, double>> terms;  // (z, coef), merged, sorted
};

Reduced Substitute(const AffineExpr& e, const LinearElimination& elim) {
  Reduced r;
  r.constant = e.constant();
  r.magnitude = std::abs(e.constant());
  std::vector<std::pair<int, double>> acc;
  for (const Term& t : e.terms()) {
    const double off = t.coefficient * elim.offset[t.index];
    r.constant += off;
    r.magnitude += std::abs(off);
    for (const auto& [z, c] : elim.map[t.index]) acc.emplace_back(z, t.coefficient * c);
  }
  std::sort(acc.begin(), acc.end());
  for (std::size_t i = 0; i < acc.size();) {
    double c = 0.0;
    std::size_t j = i;
    while (j < acc.size() && acc[j].first == acc[i].first) c += acc[j++].second;
    if (c != 0.0) r.terms.emplace_back(acc[i].first, c);
    i = j;
  }
  return r;
}

}  // namespace

std::string JoinQuoted(const std::vector<std::string>& names) {
  std::string s;
  for (std::size_t i = 0; i < names.size(); ++i) s += (i ? ", " : "") + Quote(names[i]);
  return s;
}

void NormalizeEntries(std::vector<SdpaEntry>& entries) {
  auto key_less = [](const SdpaEntry& a, const SdpaEntry& b) {
    if (a.block != b.block) return a.block < b.block;
    if (a.row != b.row) return a.row < b.row;
    return a.col < b.col;
  };
  std::stable_sort(entries.begin(), entries.end(), key_less);
  std::size_t out = 0;
  for (std::size_t i = 0; i < entries.size();) {
    SdpaEntry e = entries[i];
    std::size_t j = i + 1;
    while (j < entries.size() && !key_less(e, entries[j]) && !key_less(entries[j], e)) {
      e.value += entries[j++].value;
    }
    if (e.value != 0.0) entries[out++] = e;
    i = j;
  }
  entries.resize(out);
}

namespace {

// The presolve outcome when the linear equalities contradict each other (rows `eq_rows`).
PresolveOutcome ContradictoryEqualities(const std::vector<Program::LinearConstraint>& lin,
                                        const std::vector<int>& eq_rows, const LinearElimination& elim) {
  PresolveOutcome out;
  out.status = SolveStatus::kInfeasible;
  std::vector<std::string> names;
  out.linear_duals = VecX::Zero(static_cast<int>(lin.size()));
  for (std::size_t k = 0; k < elim.conflicting.size(); ++k) {
    const int r = eq_rows[elim.conflicting[k]];
    names.push_back(lin[r].description);
    // Σ w_e e_e(x) is the constant −(combined rhs): its sign makes it a Farkas certificate
    // once normalised by the caller; the equality multipliers are free, so any sign works.
    out.linear_duals[r] = elim.conflict_weights[k];
  }
  out.reason = "the linear equalities " + JoinQuoted(names) + " contradict each other";
  return out;
}

// What the LMI and LP blocks collect before the variables are renumbered.
struct ReducedBlocks {
  std::vector<std::vector<SdpaEntry>> Fz;     // entries per z (index nz stands for F₀)
  std::vector<int> uses;                      // entries per z
  std::vector<std::pair<int, MatX>> bad_lmis;  // constant LMIs that are not PSD
  std::vector<int> bad_rows;                  // constant LP rows that are negative
};

// One SDP block per LMI that depends on z; a constant LMI is decided here (a solver would see a
// zero row in its Schur matrix).
void AddLmiBlocks(const Program& program, const LinearElimination& elim, std::vector<SdpaBlock>& blocks,
                  ReducedBlocks& red) {
  const int nz = static_cast<int>(elim.free.size());
  const int num_lmis = static_cast<int>(program.lmis().size());
  for (int k = 0; k < num_lmis; ++k) {
    const AffineMatrix& M = program.lmis()[k].matrix;
    const int n = M.rows();
    const int block = static_cast<int>(blocks.size());
    std::vector<SdpaEntry> f0;
    std::vector<std::pair<int, SdpaEntry>> fz;
    MatX constant(n, n);
    double magnitude = 0.0;
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i <= j; ++i) {
        const Reduced r = Substitute(M(i, j), elim);
        constant(i, j) = constant(j, i) = r.constant;
        magnitude = std::max(magnitude, r.magnitude);
        if (r.constant != 0.0) f0.push_back(SdpaEntry{block, i, j, -r.constant});
        for (const auto& [z, c] : r.terms) fz.emplace_back(z, SdpaEntry{block, i, j, c});
      }
    }
    if (fz.empty()) {
      Eigen::SelfAdjointEigenSolver<MatX> es(constant);
      if (es.eigenvalues()[0] < -1e-9 * std::max(magnitude, 1e-300)) {
        const VecX v = es.eigenvectors().col(0);
        red.bad_lmis.emplace_back(k, v * v.transpose());
      }
      continue;
    }
    SdpaBlock b;
    b.kind = SdpaBlockKind::kSdp;
    b.size = n;
    b.lmi = k;
    blocks.push_back(b);
    for (SdpaEntry& e : f0) red.Fz[nz].push_back(e);
    for (auto& [z, e] : fz) {
      red.Fz[z].push_back(e);
      ++red.uses[z];
    }
  }
}

// The LP rows, all in one LP block (none when no row depends on z).
void AddLpBlock(const Program& program, const LinearElimination& elim, std::vector<SdpaBlock>& blocks,
                ReducedBlocks& red) {
  const int nz = static_cast<int>(elim.free.size());
  const auto& lin = program.linear_constraints();
  const int num_lin = static_cast<int>(lin.size());
  SdpaBlock lp;
  lp.kind = SdpaBlockKind::kLp;
  const int lp_block = static_cast<int>(blocks.size());
  for (int r = 0; r < num_lin; ++r) {
    if (lin[r].kind != LinearConstraintKind::kGreaterEqualZero) continue;
    const Reduced rd = Substitute(lin[r].expr, elim);
    if (rd.terms.empty()) {
      if (rd.constant < -1e-9 * std::max(rd.magnitude, 1e-300)) red.bad_rows.push_back(r);
      continue;
    }
    const int d = lp.size++;
    lp.linear_rows.push_back(r);
    if (rd.constant != 0.0) red.Fz[nz].push_back(SdpaEntry{lp_block, d, d, -rd.constant});
    for (const auto& [z, c] : rd.terms) {
      red.Fz[z].push_back(SdpaEntry{lp_block, d, d, c});
      ++red.uses[z];
    }
  }
  if (lp.size > 0) blocks.push_back(lp);
}

// The presolve outcome when constant constraints fail (red.bad_lmis, red.bad_rows).
PresolveOutcome ViolatedConstants(const Program& program, const ReducedBlocks& red, bool had_equalities) {
  const auto& lin = program.linear_constraints();
  const int num_lin = static_cast<int>(lin.size());
  PresolveOutcome out;
  out.status = SolveStatus::kInfeasible;
  out.lmi_duals.assign(program.lmis().size(), MatX());
  out.linear_duals = VecX::Constant(num_lin, std::numeric_limits<double>::quiet_NaN());
  for (int r = 0; r < num_lin; ++r)
    if (lin[r].kind == LinearConstraintKind::kGreaterEqualZero) out.linear_duals[r] = 0.0;
  std::vector<std::string> names;
  for (const auto& [k, Y] : red.bad_lmis) {
    out.lmi_duals[k] = Y;
    names.push_back(program.lmis()[k].description);
  }
  for (int r : red.bad_rows) {
    out.linear_duals[r] = 1.0;
    names.push_back(lin[r].description);
  }
  out.reason = (names.size() == 1 ? "the constraint " : "the constraints ") + JoinQuoted(names) +
               (names.size() == 1 ? " is" : " are") +
               " violated whatever the variables" +
               (had_equalities ? " (after substituting the linear equalities)" : "");
  return out;
}

// The presolve outcome when variables that appear in no block carry a cost (`unbounded`, z indices).
PresolveOutcome UnboundedVariables(const Program& program, const LinearElimination& elim,
                                   const std::vector<int>& unbounded) {
  PresolveOutcome out;
  out.status = SolveStatus::kDualInfeasible;
  std::vector<std::string> names;
  for (int z : unbounded) names.push_back(program.variable_name(elim.free[z]));
  const bool one = names.size() == 1;
  out.reason = std::string(one ? "variable " : "variables ") + JoinQuoted(names) +
               (one ? " has a nonzero cost coefficient but appears" :
                      " have nonzero cost coefficients but appear") +
               " in no constraint";
  return out;
}

// Header comments that make the file readable on its own: the objective, each z and each block.
void AddHeaderComments(const Program& program, SdpaProblemData& d) {
  const auto& lin = program.linear_constraints();
  d.comments.push_back("objective = c'z + " + Num(d.objective_constant) + " (minimised)");
  for (int i = 0; i < d.m; ++i) {
    d.comments.push_back("z" + std::to_string(i + 1) + " = " + OneLine(program.variable_name(d.z_source[i])));
  }
  for (std::size_t b = 0; b < d.blocks.size(); ++b) {
    if (d.blocks[b].kind == SdpaBlockKind::kSdp) {
      d.comments.push_back("block " + std::to_string(b + 1) + ": LMI " +
                           OneLine(Quote(program.lmis()[d.blocks[b].lmi].description)));
    } else {
      for (std::size_t r = 0; r < d.blocks[b].linear_rows.size(); ++r) {
        d.comments.push_back("block " + std::to_string(b + 1) + " row " + std::to_string(r + 1) + ": " +
                             OneLine(Quote(lin[d.blocks[b].linear_rows[r]].description)));
      }
    }
  }
}

}  // namespace

SdpaProblemData::SdpaProblemData(const Program& program) {
  const int N = program.num_variables();
  const auto& lin = program.linear_constraints();
  const int num_lin = static_cast<int>(lin.size());

  // 1. Equalities.
  std::vector<int> eq_rows;
  std::vector<AffineExpr> eq_exprs;
  for (int r = 0; r < num_lin; ++r) {
    if (lin[r].kind == LinearConstraintKind::kEqualZero) {
      eq_rows.push_back(r);
      eq_exprs.push_back(lin[r].expr);
    }
  }
  const LinearElimination elim = EliminateEqualities(N, eq_exprs);
  if (!elim.consistent) {
    presolved = ContradictoryEqualities(lin, eq_rows, elim);
    return;
  }
  if (!eq_rows.empty()) {
    comments.push_back("equalities eliminated: " + std::to_string(eq_rows.size()) + " (" +
                       std::to_string(N - static_cast<int>(elim.free.size())) +
                       " variables expressed through the others)");
  }

  // 2. LMI blocks, 3. LP rows (entries per z before renumbering).
  const int nz = static_cast<int>(elim.free.size());
  ReducedBlocks red;
  red.Fz.resize(nz + 1);
  red.uses.assign(nz, 0);
  AddLmiBlocks(program, elim, blocks, red);
  AddLpBlock(program, elim, blocks, red);
  if (!red.bad_lmis.empty() || !red.bad_rows.empty()) {
    presolved = ViolatedConstants(program, red, !eq_rows.empty());
    return;
  }

  // 4. Cost.
  const Reduced cost = Substitute(program.cost(), elim);
  std::vector<double> cz(nz, 0.0);
  for (const auto& [z, cf] : cost.terms) cz[z] = cf;
  objective_constant = cost.constant;

  // 5. Variables that appear in no block: unbounded when they carry a cost, else fixed at 0.
  std::vector<int> unbounded;
  std::vector<int> final_index(nz, -1);
  for (int z = 0; z < nz; ++z) {
    if (red.uses[z] > 0) {
      final_index[z] = m++;
      z_source.push_back(elim.free[z]);
    } else if (cz[z] != 0.0) {
      unbounded.push_back(z);
    }
  }
  if (!unbounded.empty()) {
    presolved = UnboundedVariables(program, elim, unbounded);
    return;
  }

  c = VecX::Zero(m);
  F.assign(m + 1, {});
  F[0] = std::move(red.Fz[nz]);
  for (int z = 0; z < nz; ++z) {
    if (final_index[z] < 0) continue;
    c[final_index[z]] = cz[z];
    F[final_index[z] + 1] = std::move(red.Fz[z]);
  }
  for (auto& f : F) NormalizeEntries(f);

  x_offset = elim.offset;
  x_map.assign(N, {});
  for (int j = 0; j < N; ++j) {
    for (const auto& [z, coef] : elim.map[j]) {
      if (final_index[z] >= 0) x_map[j].emplace_back(final_index[z], coef);
    }
  }

  if (m == 0) {
    PresolveOutcome out;
    out.status = SolveStatus::kSolved;
    out.reason = "no free variable is left after presolve and every constant constraint holds";
    presolved = std::move(out);
  }
  AddHeaderComments(program, *this);
}

VecX SdpaProblemData::ProgramPoint(const VecX& z) const {
  RCVS_DEMAND(z.size() == m);
  VecX x = x_offset;
  for (std::size_t j = 0; j < x_map.size(); ++j)
    for (const auto& [k, coef] : x_map[j]) x[j] += coef * z[k];
  return x;
}

std::optional<std::string> SdpaProblemData::Validate() const {
  if (m < 1) return "the problem has m = " + std::to_string(m) + " variables; SDPA needs m >= 1";
  if (blocks.empty()) return std::string("the problem has no blocks");
  if (c.size() != m) return "c has " + std::to_string(c.size()) + " entries, not m = " + std::to_string(m);
  if (static_cast<int>(F.size()) != m + 1) {
    return "F has " + std::to_string(F.size()) + " matrices, not m + 1 = " + std::to_string(m + 1);
  }
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    if (blocks[b].size < 1) return "block " + std::to_string(b + 1) + " has size " + std::to_string(blocks[b].size);
  }
  for (int i = 0; i < m; ++i) {
    if (!std::isfinite(c[i])) return "c[" + std::to_string(i + 1) + "] is not finite";
  }
  for (int i = 0; i <= m; ++i) {
    for (const SdpaEntry& e : F[i]) {
      // (Built with += : GCC 12 gives a false -Wrestrict on "literal" + std::string chains.)
      std::string where = "F";
      where += std::to_string(i);
      where += " entry (" + std::to_string(e.block + 1) + ", " + std::to_string(e.row + 1) + ", " +
               std::to_string(e.col + 1) + ")";
      if (e.block < 0 || e.block >= static_cast<int>(blocks.size())) return where + ": no such block";
      const SdpaBlock& b = blocks[e.block];
      if (e.row < 0 || e.col < e.row || e.col >= b.size) return where + ": outside the upper triangle";
      if (b.kind == SdpaBlockKind::kLp && e.row != e.col) return where + ": off-diagonal in an LP block";
      if (!std::isfinite(e.value)) return where + ": value is not finite";
    }
  }
  return std::nullopt;
}

void WriteSdpaStream(const SdpaProblemData& data, std::ostream& os) {
  os << "\"RCVS SDP export (SDPA sparse format): min c'z s.t. sum_i F_i z_i - F_0 >= 0\n";
  for (const std::string& c : data.comments) os << "* " << c << "\n";
  os << data.m << " = mDIM\n";
  os << data.blocks.size() << " = nBLOCK\n";
  for (std::size_t b = 0; b < data.blocks.size(); ++b) {
    const SdpaBlock& blk = data.blocks[b];
    os << (b ? " " : "") << (blk.kind == SdpaBlockKind::kLp ? -blk.size : blk.size);
  }
  os << " = bLOCKsTRUCT\n";
  for (int i = 0; i < data.m; ++i) os << (i ? " " : "") << Num(data.c[i]);
  os << "\n";
  for (std::size_t i = 0; i < data.F.size(); ++i) {
    for (const SdpaEntry& e : data.F[i]) {
      os << i << " " << e.block + 1 << " " << e.row + 1 << " " << e.col + 1 << " " << Num(e.value) << "\n";
    }
  }
}

SdpaProblemData ReadSdpaFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError("ReadSdpaFile: cannot open '" + path + "' for reading.");
  auto fail = [&path](int line, const std::string& what) -> InputError {
    return InputError("ReadSdpaFile: " + path + ":" + std::to_string(line) + ": " + what + ".");
  };
  SdpaProblemData d;
  std::string line;
  int lineno = 0;
  // Header: comment lines start with '"' or '*' (SDPA manual §6).
  std::vector<std::pair<int, std::string>> body;
  bool in_header = true;
  while (std::getline(in, line)) {
    ++lineno;
    if (in_header && !line.empty() && (line[0] == '"' || line[0] == '*')) {
      if (line[0] == '*') d.comments.push_back(line.size() > 2 ? line.substr(2) : "");
      continue;
    }
    in_header = false;
    for (char& ch : line) {
      if (ch == '{' || ch == '}' || ch == '(' || ch == ')' || ch == ',') ch = ' ';
    }
    body.emplace_back(lineno, line);
  }
  std::size_t li = 0;
  // m and nBlock: the first number on each of the next two non-empty lines (SDPA ignores the
  // rest of those lines, e.g. "= mDIM").
  auto first_int = [&](const char* what) {
    while (li < body.size() && body[li].second.find_first_not_of(" \t\r") == std::string::npos) ++li;
    if (li == body.size()) throw fail(lineno, std::string("missing ") + what);
    std::istringstream ls(body[li].second);
    long v = 0;
    if (!(ls >> v)) throw fail(body[li].first, std::string("expected an integer ") + what);
    ++li;
    return v;
  };
  const long m = first_int("mDIM");
  const long nb = first_int("nBLOCK");
  if (m < 1) throw fail(body[li - 2].first, "mDIM = " + std::to_string(m) + " must be at least 1");
  if (nb < 1) throw fail(body[li - 1].first, "nBLOCK = " + std::to_string(nb) + " must be at least 1");
  // The rest is a token stream: nBlock block sizes, m costs, then "k l i j v" quintuples.
  std::vector<std::pair<int, std::string>> tokens;
  for (; li < body.size(); ++li) {
    std::istringstream ls(body[li].second);
    std::string tok;
    while (ls >> tok) {
      if (tok == "=" || std::isalpha(static_cast<unsigned char>(tok[0]))) break;  // "= bLOCKsTRUCT"
      tokens.emplace_back(body[li].first, tok);
    }
  }
  std::size_t ti = 0;
  auto next_number = [&](const char* what) {
    if (ti == tokens.size()) throw fail(lineno, std::string("unexpected end of file, expected ") + what);
    const auto& [ln, tok] = tokens[ti++];
    char* end = nullptr;
    const double v = std::strtod(tok.c_str(), &end);
    if (end == tok.c_str() || *end != '\0') throw fail(ln, "'" + tok + "' is not a number (" + what + ")");
    return std::pair<int, double>(ln, v);
  };
  auto as_int = [&](std::pair<int, double> p, const char* what) {
    if (p.second != std::floor(p.second)) throw fail(p.first, std::string(what) + " must be an integer");
    return static_cast<int>(p.second);
  };
  d.m = static_cast<int>(m);
  for (long b = 0; b < nb; ++b) {
    const auto p = next_number("a block size");
    const int s = as_int(p, "a block size");
    if (s == 0) throw fail(p.first, "block size 0");
    SdpaBlock blk;
    blk.kind = s < 0 ? SdpaBlockKind::kLp : SdpaBlockKind::kSdp;
    blk.size = std::abs(s);
    d.blocks.push_back(blk);
  }
  d.c = VecX(m);
  for (long i = 0; i < m; ++i) d.c[i] = next_number("a cost coefficient").second;
  d.F.assign(m + 1, {});
  while (ti < tokens.size()) {
    const auto pk = next_number("the matrix number");
    const int k = as_int(pk, "the matrix number");
    const int l = as_int(next_number("the block number"), "the block number");
    const int i = as_int(next_number("the row"), "the row");
    const int j = as_int(next_number("the column"), "the column");
    const double v = next_number("the value").second;
    if (k < 0 || k > m) throw fail(pk.first, "matrix number " + std::to_string(k) + " is outside [0, mDIM]");
    if (l < 1 || l > nb) throw fail(pk.first, "block number " + std::to_string(l) + " is outside [1, nBLOCK]");
    const SdpaBlock& blk = d.blocks[l - 1];
    int r = std::min(i, j), cl = std::max(i, j);
    if (r < 1 || cl > blk.size) {
      throw fail(pk.first, "entry (" + std::to_string(i) + ", " + std::to_string(j) +
                               ") is outside block " + std::to_string(l) + " of size " + std::to_string(blk.size));
    }
    if (blk.kind == SdpaBlockKind::kLp && r != cl) {
      throw fail(pk.first, "off-diagonal entry in LP block " + std::to_string(l));
    }
    d.F[k].push_back(SdpaEntry{l - 1, r - 1, cl - 1, v});
  }
  for (auto& f : d.F) NormalizeEntries(f);
  d.x_offset = VecX::Zero(m);
  d.x_map.assign(m, {});
  for (int i = 0; i < m; ++i) {
    d.x_map[i].emplace_back(i, 1.0);
    d.z_source.push_back(i);
  }
  return d;
}

}  // namespace rcvs::sdp::internal

namespace rcvs::sdp {

void WriteSdpaFile(const Program& program, const std::string& path) {
  const internal::SdpaProblemData data(program);
  if (data.presolved) {
    throw RunError("WriteSdpaFile: the problem was decided before any solver (" +
                   data.presolved->reason + "), so there is no SDP to write to '" + path + "'.");
  }
  std::ofstream out(path);
  if (!out) throw RunError("WriteSdpaFile: cannot open '" + path + "' for writing.");
  internal::WriteSdpaStream(data, out);
  out.close();
  if (!out) throw RunError("WriteSdpaFile: writing '" + path + "' failed.");
}

}  // namespace rcvs::sdp
