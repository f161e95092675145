// The presentation of a MIP simulation (app/mip_sim_output.h): the trajectory CSV and the
// self-contained animation.
#include "app/mip_sim_output.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

namespace rapid::app {
namespace {

TEST(MipSimOutput, WritesCsvAndAnimation) {
  const robots::MipModel model{robots::eyeFlingParameters()};
  const robots::MipController controller = robots::designMipController(model);
  robots::MipSimOptions o;
  o.duration_s = 0.5;
  const robots::MipSimResult r = robots::simulateMip(model, controller, o);
  const std::string csv = mipTrajectoryCsv(r);
  EXPECT_EQ(csv.rfind("t_s,phi_rad,theta_rad,", 0), 0u);
  EXPECT_EQ(static_cast<std::size_t>(std::count(csv.begin(), csv.end(), '\n')),
            r.samples.size() + 1);
  // Each row is the sample it came from: the last row's time and x = -r*phi.
  const std::string last = csv.substr(csv.rfind('\n', csv.size() - 2) + 1);
  std::istringstream row(last);
  double t = 0.0, phi = 0.0, theta = 0.0, phid = 0.0, thetad = 0.0, x = 0.0;
  char comma = 0;
  row >> t >> comma >> phi >> comma >> theta >> comma >> phid >> comma >> thetad >> comma >> x;
  EXPECT_NEAR(t, r.samples.back().t_s, 1e-9);
  EXPECT_NEAR(phi, r.samples.back().x(0), 1e-8 * (1.0 + std::abs(phi)));
  EXPECT_NEAR(x, -r.wheel_radius_m * r.samples.back().x(0), 1e-8);
  const std::string html = mipAnimationHtml(r, model.parameters());
  EXPECT_NE(html.find("<canvas"), std::string::npos);
  EXPECT_NE(html.find("\"frames\""), std::string::npos);
  EXPECT_EQ(html.find("http"), std::string::npos);  // self-contained
}

}  // namespace
}  // namespace rapid::app
