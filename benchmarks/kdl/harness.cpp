// KDL peer for benchmarks/observer.py: orocos KDL's ChainExternalWrenchEstimator over a joint log.
//
// Build (benchmarks/observer.py does it): g++ -O2 -std=c++17 -I/usr/include/eigen3
//   benchmarks/kdl/harness.cpp -o kdl_harness -lorocos-kdl   (Debian: liborocos-kdl-dev)
//
// Usage: kdl_harness CHAIN.txt LOG.bin OUT.bin GAIN
//   CHAIN.txt (written from the Pinocchio model by benchmarks/observer.py):
//     nj
//     gx gy gz                                   gravity in the base frame, m/s^2
//     nj lines: px py pz r00 r01 r02 r10 r11 r12 r20 r21 r22 ax ay az m cx cy cz Ixx Ixy Ixz Iyy Iyz Izz
//        the joint's placement in its parent joint's frame, its axis in its own frame, and the
//        link's mass, centre of mass and rotational inertia about the centre of mass (own frame)
//     1 line: px py pz r00 .. r22                the tool frame in the last joint's frame
//   LOG.bin: N rows of 1 + 3 nj doubles (t, q, v, tau), uniform clock.
//   OUT.bin: N rows of 6 doubles, the estimated wrench [f; m] (base axes, at the tool point).
// Prints: samples, loop seconds, wall and CPU microseconds per sample.
#include <kdl/chain.hpp>
#include <kdl/chaindynparam.hpp>
#include <kdl/chainexternalwrenchestimator.hpp>

#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <iostream>
#include <vector>

static KDL::Frame read_frame(std::istream& in) {
  double p[3], r[9];
  for (double& x : p) in >> x;
  for (double& x : r) in >> x;
  return KDL::Frame(KDL::Rotation(r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8]),
                    KDL::Vector(p[0], p[1], p[2]));
}

int main(int argc, char** argv) {
  if (argc != 5 && argc != 6) {
    std::cerr << "usage: kdl_harness CHAIN.txt LOG.bin OUT.bin GAIN [dynamics]\n";
    return 2;
  }
  std::ifstream cf(argv[1]);
  unsigned nj = 0;
  double g[3];
  cf >> nj >> g[0] >> g[1] >> g[2];
  if (!cf || nj == 0) {
    std::cerr << "bad chain file " << argv[1] << "\n";
    return 2;
  }
  KDL::Chain chain;
  for (unsigned i = 0; i < nj; ++i) {
    KDL::Frame placement = read_frame(cf);
    double a[3], m, c[3], I[6];
    cf >> a[0] >> a[1] >> a[2] >> m >> c[0] >> c[1] >> c[2];
    for (double& x : I) cf >> x;
    // the joint turns about its axis through the joint frame's origin, expressed in the parent
    KDL::Joint joint("j" + std::to_string(i), placement.p, placement.M * KDL::Vector(a[0], a[1], a[2]),
                     KDL::Joint::RotAxis);
    KDL::RotationalInertia Ic(I[0], I[3], I[5], I[1], I[2], I[4]);
    KDL::RigidBodyInertia inertia(m, KDL::Vector(c[0], c[1], c[2]), Ic);
    chain.addSegment(KDL::Segment("l" + std::to_string(i), joint, placement, inertia));
  }
  KDL::Frame tool = read_frame(cf);
  if (!cf) {
    std::cerr << "bad chain file " << argv[1] << "\n";
    return 2;
  }
  chain.addSegment(KDL::Segment("tool", KDL::Joint(KDL::Joint::Fixed), tool));

  std::ifstream lf(argv[2], std::ios::binary | std::ios::ate);
  const std::size_t width = 1 + 3 * nj;
  const std::size_t bytes = static_cast<std::size_t>(lf.tellg());
  const std::size_t n = bytes / (width * sizeof(double));
  if (n < 2) {
    std::cerr << "log " << argv[2] << " has fewer than 2 rows\n";
    return 2;
  }
  std::vector<double> log(n * width);
  lf.seekg(0);
  lf.read(reinterpret_cast<char*>(log.data()), static_cast<std::streamsize>(n * width * sizeof(double)));
  const double dt = log[width] - log[0];
  const double gain = std::atof(argv[4]);

  KDL::ChainExternalWrenchEstimator est(chain, KDL::Vector(g[0], g[1], g[2]), 1.0 / dt, gain, 0.0);
  KDL::JntArray q(nj), v(nj), tau(nj);
  auto load = [&](std::size_t k) {
    const double* row = &log[k * width];
    for (unsigned j = 0; j < nj; ++j) {
      q(j) = row[1 + j];
      v(j) = row[1 + nj + j];
      tau(j) = row[1 + 2 * nj + j];
    }
  };
  std::vector<double> out(n * 6, 0.0);
  load(0);
  if (argc == 6) {  // check of the chain: M(q), C(q, v) v and g(q) of row 0, one line each
    KDL::ChainDynParam dyn(chain, KDL::Vector(g[0], g[1], g[2]));
    KDL::JntSpaceInertiaMatrix M(nj);
    KDL::JntArray c(nj), gt(nj);
    dyn.JntToMass(q, M);
    dyn.JntToCoriolis(q, v, c);
    dyn.JntToGravity(q, gt);
    for (unsigned i = 0; i < nj; ++i)
      for (unsigned j = 0; j < nj; ++j) std::printf("%.17g ", M(i, j));
    std::printf("\n");
    for (unsigned i = 0; i < nj; ++i) std::printf("%.17g ", c(i));
    std::printf("\n");
    for (unsigned i = 0; i < nj; ++i) std::printf("%.17g ", gt(i));
    std::printf("\n");
    return 0;
  }
  auto t0 = std::chrono::steady_clock::now();
  const std::clock_t c0 = std::clock();
  est.setInitialMomentum(q, v);
  for (std::size_t k = 0; k < n; ++k) {
    load(k);
    KDL::Wrench w;
    if (est.JntToExtWrench(q, v, tau, w) < 0) {
      std::cerr << "ChainExternalWrenchEstimator failed at row " << k << "\n";
      return 1;
    }
    for (int i = 0; i < 3; ++i) {
      out[6 * k + i] = w.force(i);
      out[6 * k + 3 + i] = w.torque(i);
    }
  }
  auto t1 = std::chrono::steady_clock::now();
  const double cpu = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
  const double secs = std::chrono::duration<double>(t1 - t0).count();
  std::ofstream of(argv[3], std::ios::binary);
  of.write(reinterpret_cast<const char*>(out.data()), static_cast<std::streamsize>(out.size() * sizeof(double)));
  std::printf("%zu %.6f %.4f %.4f\n", n, secs, secs / static_cast<double>(n) * 1e6,
              cpu / static_cast<double>(n) * 1e6);
  return 0;
}
