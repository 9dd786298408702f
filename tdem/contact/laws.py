"""The contact law as one pure Taichi function, composed from a scene's slots with ``ti.static``
(the equations are in :mod:`tdem.contact`)."""
from tdem.backend.taichi_api import ti
from tdem.contact.slots import EPSD_STIFFNESS_FACTOR, WILLETT_LINEAR, WILLETT_QUADRATIC, ContactSlots


def make_contact_law(slots: ContactSlots, real=ti.f64):
    """Return the pure ``@ti.func`` contact law for ``slots``, its arithmetic in ``real`` (the
    engine's is f64; ``bench/f32_law.py`` measures an f32 law in a Taichi started with
    ``default_fp=ti.f32``, so that its literals are f32 too).

    Signature of the returned function (all SI)::

        law(overlap δ [m; < 0 a gap, only with cohesion], normal [unit, j→i], normal_speed [m/s],
            tangential_velocity [m/s], relative_spin ω_i − ω_j [rad/s],
            pair [pair.<name>: the names of pair_parameters], history [slots.history_size numbers],
            time_step [s])
          -> (force_on_i [N], tangential_force_on_i [N], rolling_torque_on_i [N·m], new_history)

    Parameters come per pair of particle kinds (types have one mass each), so that a Hertz
    contact costs four square roots and two divisions while it sticks (square roots and
    divisions dominate the cost of a contact).
    """
    hertz = slots.normal == "hertz"
    use_history = slots.tangential == "history"
    rescale_history = slots.history_rotation == "rescale"
    limit_force = slots.limit_force
    tangential_damping = slots.tangential_damping
    rolling = slots.rolling
    cohesion = slots.cohesion
    history_size = slots.history_size
    epsd = rolling == "epsd"
    bridges = cohesion == "capillary"
    zero3 = ti.Vector([0.0, 0.0, 0.0], dt=real)

    @ti.func
    def history_vector(displacement, rolling_spring, bridge):
        """The contact history in the layout of ``slots.history_parts``."""
        result = ti.Vector([0.0] * history_size, dt=real)
        for k in ti.static(range(3)):
            result[k] = displacement[k]
        if ti.static(epsd):
            for k in ti.static(range(3)):
                result[3 + k] = rolling_spring[k]
        if ti.static(bridges):
            result[history_size - 1] = bridge
        return result

    @ti.func
    def cohesive_force(overlap, pair: ti.template()):
        """The force of the cohesion slot along −n at overlap δ (gap −δ), N: attractive
        positive."""
        magnitude = 0.0
        if ti.static(cohesion == "van_der_waals"):
            gap = ti.max(-overlap, pair.minimum_separation)
            magnitude = pair.hamaker_constant * pair.effective_radius / (6.0 * gap * gap)
        elif ti.static(cohesion == "electrostatic"):
            centre_distance = pair.contact_distance - overlap
            magnitude = -pair.coulomb_constant / (centre_distance * centre_distance)
        elif ti.static(cohesion == "capillary"):
            if -overlap < pair.rupture_distance:
                scaled = ti.max(-overlap, 0.0) * pair.bridge_scale
                magnitude = pair.capillary_force / (1.0 + WILLETT_LINEAR * scaled + WILLETT_QUADRATIC * scaled * scaled)
        return magnitude

    @ti.func
    def contact(overlap, normal, normal_speed, tangential_velocity, relative_spin, pair: ti.template(), history,
                time_step):
        """The touching part: normal, tangential and rolling."""
        stiffness_factor = 1.0  # Hertz: sqrt(R* δ), m; Hooke: 1
        damping_factor = 1.0  # Hertz: (R* δ)^¼; Hooke: 1
        if ti.static(hertz):
            stiffness_factor = ti.sqrt(pair.effective_radius * overlap)
            damping_factor = ti.sqrt(stiffness_factor)
        normal_stiffness = pair.normal_stiffness * stiffness_factor
        normal_force = normal_stiffness * overlap - pair.normal_damping * damping_factor * normal_speed
        if ti.static(limit_force):
            normal_force = ti.max(normal_force, 0.0)
        tangential_force = zero3
        new_displacement = zero3
        if ti.static(use_history):
            tangential_stiffness = pair.tangential_stiffness * stiffness_factor
            displacement = ti.Vector([history[0], history[1], history[2]])
            if ti.static(rescale_history):
                # rotate the old spring onto the current tangent plane, keeping its length
                length_squared = displacement.norm_sqr()
                displacement -= displacement.dot(normal) * normal
                projected_squared = displacement.norm_sqr()
                if projected_squared > 0.0:
                    displacement *= ti.sqrt(length_squared / projected_squared)
                displacement += tangential_velocity * time_step
            else:
                displacement += tangential_velocity * time_step
                displacement -= displacement.dot(normal) * normal
            tangential_force = -tangential_stiffness * displacement
            spring_force_squared = tangential_stiffness * tangential_stiffness * displacement.norm_sqr()
            coulomb_limit = pair.friction * ti.abs(normal_force)
            if spring_force_squared > coulomb_limit * coulomb_limit:
                # sliding: cap the spring at the Coulomb limit, no damping
                cap = coulomb_limit / ti.sqrt(spring_force_squared)
                tangential_force *= cap
                displacement *= cap
            else:
                if ti.static(tangential_damping):
                    tangential_force -= pair.tangential_damping * damping_factor * tangential_velocity
            new_displacement = displacement
        rolling_torque = zero3
        new_rolling = zero3
        if ti.static(rolling == "cdt"):
            spin = relative_spin.norm()
            if spin > 0.0:
                resisting = (pair.rolling_friction * normal_stiffness * overlap * pair.effective_radius / spin
                             ) * relative_spin
                rolling_torque = -(resisting - resisting.dot(normal) * normal)
        elif ti.static(rolling == "epsd"):
            rolling_spin = relative_spin - relative_spin.dot(normal) * normal
            rolling_stiffness = (EPSD_STIFFNESS_FACTOR * normal_stiffness * pair.rolling_friction ** 2
                                 * pair.effective_radius ** 2)
            spring = ti.Vector([history[3], history[4], history[5]]) + rolling_stiffness * time_step * rolling_spin
            spring_magnitude = spring.norm()
            limit = ti.abs(normal_force) * pair.effective_radius * pair.rolling_friction
            resisting = spring
            if spring_magnitude > limit:
                spring *= limit / spring_magnitude  # full mobilisation: no dashpot
                resisting = spring
            else:
                resisting = spring + pair.rolling_damping * ti.sqrt(rolling_stiffness) * rolling_spin
            new_rolling = spring
            rolling_torque = -resisting
        force = normal_force * normal + tangential_force
        return force, tangential_force, rolling_torque, new_displacement, new_rolling

    @ti.func
    def law(overlap, normal, normal_speed, tangential_velocity, relative_spin, pair: ti.template(), history,
            time_step):
        force, tangential_force, rolling_torque = zero3, zero3, zero3
        displacement, rolling_spring, bridge = zero3, zero3, 0.0
        if ti.static(cohesion == "none"):
            # the caller calls only while touching
            force, tangential_force, rolling_torque, displacement, rolling_spring = contact(
                overlap, normal, normal_speed, tangential_velocity, relative_spin, pair, history, time_step)
        else:
            if overlap > 0.0:
                force, tangential_force, rolling_torque, displacement, rolling_spring = contact(
                    overlap, normal, normal_speed, tangential_velocity, relative_spin, pair, history, time_step)
            if ti.static(bridges):
                # a bridge forms at contact and lasts until the gap exceeds the rupture distance
                bridge = history[history_size - 1]
                if overlap > 0.0:
                    bridge = 1.0
                if -overlap >= pair.rupture_distance:
                    bridge = 0.0
                force -= bridge * cohesive_force(overlap, pair) * normal
            else:
                force -= cohesive_force(overlap, pair) * normal
        return force, tangential_force, rolling_torque, history_vector(displacement, rolling_spring, bridge)

    return law
