// The presentation of a MIP simulation (app/mip_sim_output.h): the trajectory CSV and the
// self-contained animation; the animation page all of `rapid sim --animate` shares.
#include "app/mip_sim_output.h"
#include "app/robot_output.h"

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

TEST(AnimationPage, EmbedsItsDataSoNoStringEndsTheScript) {
  nlohmann::json data;
  data["frames"] = nlohmann::json::array({1, 2});
  data["label"] = "a</script><b>x";
  const std::string html = animationPage("robot </script> name", "legend text", data,
                                         "\nfunction draw() { seek.value = i; }\n");
  // The page's own closing tag is the only one; the strings read back as they were.
  EXPECT_EQ(html.find("</script>"), html.rfind("</script>"));
  EXPECT_NE(html.find(R"("a<\/script><b>x")"), std::string::npos);
  EXPECT_NE(html.find(R"(const T = "robot <\/script> name";)"), std::string::npos);
  EXPECT_NE(html.find("<p>legend text</p>"), std::string::npos);
  EXPECT_NE(html.find("function draw() { seek.value = i; }"), std::string::npos);
  EXPECT_NE(html.find("setInterval("), std::string::npos);  // the player
  EXPECT_EQ(html.find("http"), std::string::npos);          // self-contained
  // The embedded data is the JSON given, once the escape is undone.
  const std::size_t from = html.find("const D = ") + 10;
  std::string embedded = html.substr(from, html.find(";\nconst T") - from);
  for (std::size_t at = embedded.find("<\\/"); at != std::string::npos;
       at = embedded.find("<\\/")) {
    embedded.replace(at, 3, "</");
  }
  EXPECT_EQ(nlohmann::json::parse(embedded), data);
}

}  // namespace
}  // namespace rapid::app
