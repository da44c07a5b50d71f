<!--
  Cart-pole for jaxctl.plants.cartpole_mjx: the same system as jaxctl.plants.CartPole with its defaults.

  - cart: mass M = 1.0 kg on a frictionless slide joint along x (qpos[0] = p, m);
  - pole: uniform rod of mass m = 0.1 kg and length 2 l = 1.0 m, hinged at the cart; centre of mass
    l = 0.5 m above the pivot, inertia about its centre m (2 l)^2 / 12 = 0.1 / 12 kg m^2 about the
    hinge axis (qpos[1] = theta, rad; 0 = upright, positive tilts the pole towards +x);
  - gravity 9.8 m/s^2; no damping, armature, friction loss, joint limits or contacts;
  - one motor on the slider, gear 1, unlimited: ctrl[0] = F, the force on the cart in N;
  - MuJoCo's default semi-implicit Euler integrator with a 10 ms step (qvel += h qacc, then
    qpos += h qvel): the cheapest step for large MJX batches. For RK4 (jaxctl.simulate's integrator for
    the analytic CartPole) set integrator="RK4" below, or mj_model.opt.integrator before from_model.

  The visual geoms carry no mass (inertiafromgeom="false": the inertial elements define the bodies)
  and do not collide.
-->
<mujoco model="jaxctl_cartpole">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.01" gravity="0 0 -9.8" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <default>
    <joint damping="0" armature="0" frictionloss="0"/>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <geom name="rail" type="capsule" fromto="-3 0 0 3 0 0" size="0.01" rgba="0.5 0.5 0.5 1"/>
    <body name="cart" pos="0 0 0">
      <joint name="slider" type="slide" axis="1 0 0"/>
      <inertial pos="0 0 0" mass="1.0" diaginertia="1e-3 1e-3 1e-3"/>
      <geom name="cart" type="box" size="0.2 0.1 0.05" rgba="0.2 0.4 0.8 1"/>
      <body name="pole" pos="0 0 0">
        <joint name="hinge" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0.5" mass="0.1" diaginertia="0.008333333333333333 0.008333333333333333 1e-9"/>
        <geom name="pole" type="capsule" fromto="0 0 0 0 0 1" size="0.02" rgba="0.8 0.3 0.2 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="force" joint="slider" gear="1"/>
  </actuator>
</mujoco>
